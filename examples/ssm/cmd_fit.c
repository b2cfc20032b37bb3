/* ssm fit | segment | dice, and ssm eval --segment: active shape model fitting (Cootes, Taylor,
   Cooper & Graham, "Active shape models - their training and application", CVIU 61(1) 1995) of
   a model to a label volume or a grey-level image, composed from the headers:
     simplex_mesh.h  normals, trilinear profiles and the boundary search along them
                     (smesh_vertex_normals, smesh_boundary_search), the blurred masks of the
                     coarse levels (smesh_antialias), marching cubes and surface distances
     ssm_pca.h       the pose + shape step under the +-k sqrt(lambda) or Mahalanobis constraint
                     (ssm_fit_points_ws)
     gmm_reg.h       the automatic initial pose (GMM-L2 similarity of the mean onto the target's
                     surface, through place.c's cli_place)
     synth.h         voxelisation of the fitted mesh (synth_voxelize, exact ray parity)
   The loop: from the initial pose, per resolution level (coarse: blurred mask, wide search;
   fine: the mask itself, narrow search) search every landmark's normal for the boundary, fit
   pose and b to the targets with the search weights, rebuild the shape T(mean + P b), until
   the mean landmark move is below the tolerance. docs/fit.md. */
#define _POSIX_C_SOURCE 200809L
#include "cli.h"
#include "shape_io.h"
#include "ssm_pca.h"
#include "simplex_mesh.h"
#include "gmm_reg.h"
#include "synth.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>

#define FIT_MAX_LEVELS 4

enum { FIT_INIT_GMM = 0, FIT_INIT_MEAN = 1 };

typedef struct fit_opts {
    int init;             /* FIT_INIT_* */
    int image;            /* 0: label volume (non-zero = foreground), 1: grey image (edges) */
    int pose;             /* ssm_align_mode of the pose (default similarity) */
    int constraint;       /* ssm_constraint (default box) */
    double k;             /* constraint limit in sd (default 3) */
    int levels;           /* resolution levels (default 3) */
    int max_iter;         /* iterations per level (default 30) */
    double tol;           /* stop a level when the mean landmark move is below tol x the
                             smallest spacing (the finest level; x2 per coarser level; 0.02) */
    double offset[3];     /* translation added to the initial pose (mm, world): tests, studies */
    int verbose;          /* progress per level on stderr (fit, segment; not eval) */
    int inner;            /* point-to-plane steps per search (fit_planes; default 40, 1 = classic) */
    double image_sigma;   /* --image: the least Gaussian blur (mm) of the image before the edge
                             search at every level (default: the smallest spacing; 0 = raw) */
    int polarity;         /* --image: smesh_polarity of the edge (default either sign) */
} fit_opts;

typedef struct fit_info {
    int levels, iterations[FIT_MAX_LEVELS], total_iterations, converged, constrained;
    double last_move_mm;  /* mean landmark move of the last iteration */
    double residual_mm;   /* mean distance of the landmarks to their targets (final search) */
    double rms_mm;        /* weighted RMS of the last pose + shape step */
    double found;         /* fraction of landmarks with a boundary in the final search */
    double mahalanobis;   /* sqrt(sum b^2 / lambda) */
    double seconds, seconds_init;
    double scale, R[9], t[3]; /* pose model -> world */
} fit_info;

/* A volume in the tool's frames: world = origin + D q, q = spacing .* index. */
typedef struct fit_vol {
    size_t dims[3], n;
    double spacing[3], origin[3], D[9];
    float *data;
    uint8_t *mask;        /* label volumes: data != 0 */
    size_t fg;
    double centroid[3];   /* world: of the foreground (labels) or of the grid (images) */
} fit_vol;

static void fit_vol_free(fit_vol *v)
{
    free(v->data); free(v->mask);
    memset(v, 0, sizeof *v);
}

/* world -> q (D orthonormal: D^T) */
static void to_q(const fit_vol *v, const double *w, double *q, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++) {
        double a = w[3 * i] - v->origin[0], b = w[3 * i + 1] - v->origin[1], c = w[3 * i + 2] - v->origin[2];
        q[3 * i] = v->D[0] * a + v->D[3] * b + v->D[6] * c;
        q[3 * i + 1] = v->D[1] * a + v->D[4] * b + v->D[7] * c;
        q[3 * i + 2] = v->D[2] * a + v->D[5] * b + v->D[8] * c;
    }
}
static void dir_to_q(const fit_vol *v, const double *w, double *q, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++) {
        double a = w[3 * i], b = w[3 * i + 1], c = w[3 * i + 2];
        q[3 * i] = v->D[0] * a + v->D[3] * b + v->D[6] * c;
        q[3 * i + 1] = v->D[1] * a + v->D[4] * b + v->D[7] * c;
        q[3 * i + 2] = v->D[2] * a + v->D[5] * b + v->D[8] * c;
    }
}

/* Reads a volume; label volumes need a foreground and a background. -1 after a message. */
static int fit_vol_load(const char *cmd, const char *path, int image, fit_vol *out)
{
    sio_volume v;
    sio_error e;
    sio_result sr;
    size_t i, j, k, a;
    double c[3] = {0, 0, 0}, dtd;
    struct stat st;
    memset(out, 0, sizeof *out);
    memset(&v, 0, sizeof v);
    memset(&e, 0, sizeof e);
    if (stat(path, &st) == 0 && S_ISDIR(st.st_mode)) { fprintf(stderr, "ssm %s: %s: is a directory, not a volume\n", cmd, path); return -1; }
    sr = sio_read_volume_file(&v, path, &e);
    if (sr != SIO_OK) { fprintf(stderr, "ssm %s: %s: %s\n", cmd, path, e.msg[0] ? e.msg : sio_result_string(sr)); return -1; }
    out->dims[0] = v.nx; out->dims[1] = v.ny; out->dims[2] = v.nz;
    out->n = v.nx * v.ny * v.nz;
    for (a = 0; a < 3; a++) { out->spacing[a] = v.spacing[a]; out->origin[a] = v.origin[a]; }
    memcpy(out->D, v.direction, sizeof out->D);
    /* the fit works in q = D^T (world - origin): D must be a rotation or a reflection */
    for (i = 0, dtd = 0; i < 3; i++)
        for (j = 0; j < 3; j++) {
            double s = 0;
            for (k = 0; k < 3; k++) s += out->D[3 * k + i] * out->D[3 * k + j];
            dtd += fabs(s - (i == j));
        }
    if (!(dtd < 1e-4)) { fprintf(stderr, "ssm %s: %s: direction matrix is not orthonormal (sheared grids are not supported)\n", cmd, path); sio_volume_free(&v); return -1; }
    out->data = (float *)malloc(out->n * sizeof(float));
    if (!out->data) { fprintf(stderr, "ssm %s: out of memory\n", cmd); sio_volume_free(&v); return -1; }
    memcpy(out->data, v.data, out->n * sizeof(float));
    sio_volume_free(&v);
    for (i = 0; i < out->n; i++)
        if (!isfinite(out->data[i])) { fprintf(stderr, "ssm %s: %s: voxel %lu is not finite\n", cmd, path, (unsigned long)i); fit_vol_free(out); return -1; }
    if (!image) {
        out->mask = (uint8_t *)malloc(out->n);
        if (!out->mask) { fprintf(stderr, "ssm %s: out of memory\n", cmd); fit_vol_free(out); return -1; }
        for (k = 0, i = 0; k < out->dims[2]; k++)
            for (j = 0; j < out->dims[1]; j++)
                for (a = 0; a < out->dims[0]; a++, i++) {
                    out->mask[i] = out->data[i] != 0.0f;
                    if (out->mask[i]) {
                        out->fg++;
                        c[0] += (double)a * out->spacing[0]; c[1] += (double)j * out->spacing[1]; c[2] += (double)k * out->spacing[2];
                    }
                }
        if (out->fg == 0) { fprintf(stderr, "ssm %s: %s: empty mask (no non-zero voxel)\n", cmd, path); fit_vol_free(out); return -1; }
        if (out->fg == out->n) { fprintf(stderr, "ssm %s: %s: every voxel is foreground (no boundary to fit)\n", cmd, path); fit_vol_free(out); return -1; }
        for (a = 0; a < 3; a++) c[a] /= (double)out->fg;
    } else {
        for (a = 0; a < 3; a++) c[a] = 0.5 * (double)(out->dims[a] - 1) * out->spacing[a];
    }
    cli_frame_to_world(c, 1, out->origin, out->D);
    memcpy(out->centroid, c, sizeof c);
    return 0;
}

static double min_spacing(const fit_vol *v)
{
    double h = v->spacing[0];
    if (v->spacing[1] < h) h = v->spacing[1];
    if (v->spacing[2] < h) h = v->spacing[2];
    return h;
}

/* GMM-L2 similarity (gmm_reg.h, Jian & Vemuri 2011) of the mean's points onto the mask's
   surface points, on grid subsets of FIT_GMM_POINTS points each (the ASM iterations refine the
   pose after it, so a coarse schedule suffices). */
#ifndef FIT_GMM_POINTS
#define FIT_GMM_POINTS 400
#endif
static int gmm_similarity(double T[16], const double *mv, size_t m, const double *fx, size_t n, char *err, size_t en)
{
    static const double sc[3] = {1.0, 0.5, 0.3};
    size_t na, nb, target = FIT_GMM_POINTS;
    gmmreg_gmm_params gp;
    gmmreg_gmm_info gi;
    gmmreg_result r;
    double *ga, *gb;
    if (getenv("SSM_FIT_GMM_POINTS")) target = (size_t)atol(getenv("SSM_FIT_GMM_POINTS"));
    ga = cli_grid_subset_points(mv, m, target, &na);
    gb = cli_grid_subset_points(fx, n, target, &nb);
    if (!ga || !gb) { free(ga); free(gb); snprintf(err, en, "out of memory"); return -1; }
    memset(&gp, 0, sizeof gp);
    gp.model = GMMREG_SIMILARITY; gp.dim = 3; gp.scales = sc; gp.nscales = 3;
    r = gmmreg_gmm(T, ga, na, gb, nb, &gp, &gi, NULL);
    free(ga); free(gb);
    if (r != GMMREG_OK) { snprintf(err, en, "GMM-L2 placement: %s", gmmreg_result_string(r)); return -1; }
    return 0;
}

/* Initial shape (world): the mean in its own orientation, centred on the volume's centroid,
   then (gmm) the GMM-L2 similarity of it onto the mask's marching-cubes surface. */
static int fit_init(const ssm_model *m, const fit_vol *v, const fit_opts *o, double *x, char *err, size_t en)
{
    size_t i, N = m->n_points;
    double c[3] = {0, 0, 0};
    int a;
    for (i = 0; i < N; i++) for (a = 0; a < 3; a++) c[a] += (double)m->mean[3 * i + a];
    for (a = 0; a < 3; a++) c[a] /= (double)N;
    for (i = 0; i < N; i++) for (a = 0; a < 3; a++) x[3 * i + a] = (double)m->mean[3 * i + a] - c[a] + v->centroid[a];
    if (o->init == FIT_INIT_GMM) {
        smesh_grid g;
        smesh_trimesh tm;
        smesh_result r;
        cli_place_result pr;
        double *sp;
        if (o->image) { snprintf(err, en, "--init gmm needs a label volume (use --init mean with --image)"); return -1; }
        memset(&g, 0, sizeof g);
        g.data = v->mask; g.type = SMESH_U8;
        for (a = 0; a < 3; a++) { g.dims[a] = v->dims[a]; g.spacing[a] = v->spacing[a]; }
        memset(&tm, 0, sizeof tm);
        r = smesh_mc(&tm, &g, NULL, NULL);
        if (r != SMESH_OK) { snprintf(err, en, "surface of the mask: %s", smesh_result_string(r)); return -1; }
        sp = (double *)malloc(sizeof(double) * 3 * tm.n_points);
        if (!sp) { smesh_trimesh_free(&tm); snprintf(err, en, "out of memory"); return -1; }
        for (i = 0; i < 3 * tm.n_points; i++) sp[i] = (double)tm.points[i];
        cli_frame_to_world(sp, tm.n_points, v->origin, v->D);
        a = gmm_similarity(pr.T, x, N, sp, tm.n_points, err, en);
        free(sp);
        smesh_trimesh_free(&tm);
        if (a) return -1;
        cli_apply_affine(x, x, N, pr.T);
    }
    for (i = 0; i < N; i++) for (a = 0; a < 3; a++) x[3 * i + a] += o->offset[a];
    return 0;
}

/* Level l of L: Gaussian sigma (0 = the mask itself) and search range, in units of the
   smallest spacing h: sigma 2h, h, then none; range 8h, 4h, 2h (halved per level). */
static void level_params(int l, int L, double h, double *sigma, double *range)
{
    int e = L - 1 - l;
    *sigma = e == 0 ? 0.0 : h * ldexp(1.0, e - 1);
    *range = 2 * h * ldexp(1.0, e);
}

typedef struct fit_work {
    double *q, *nw, *nq, *tq, *tw, *w, *b;
    void *ws;
    size_t ws_bytes;
} fit_work;

static void fit_work_free(fit_work *w)
{
    free(w->q); free(w->nw); free(w->nq); free(w->tq); free(w->tw); free(w->w); free(w->b); free(w->ws);
    memset(w, 0, sizeof *w);
}

/* One search: targets (world) and weights for the shape x (world). */
static int fit_search(const fit_vol *v, const smesh_grid *g, const smesh_boundary_params *bp, const double *x,
                      size_t N, const uint32_t *tris, size_t nt, fit_work *W, smesh_boundary_info *bi, char *err, size_t en)
{
    smesh_result r = smesh_vertex_normals(W->nw, x, N, tris, nt);
    if (r != SMESH_OK) { snprintf(err, en, "normals: %s", smesh_result_string(r)); return -1; }
    to_q(v, x, W->q, N);
    dir_to_q(v, W->nw, W->nq, N);
    r = smesh_boundary_search(W->tq, W->w, NULL, g, W->q, W->nq, N, bp, bi);
    if (r != SMESH_OK) { snprintf(err, en, "boundary search: %s", smesh_result_string(r)); return -1; }
    memcpy(W->tw, W->tq, sizeof(double) * 3 * N);
    cli_frame_to_world(W->tw, N, v->origin, v->D);
    return 0;
}

/* Pose and b for the boundary points c = W->tw with the search normals n = W->nw (world) and
   weights W->w. A boundary point only says where the surface crosses the normal line, so what is
   known is the plane through c_i normal to n_i; fitting the model's points to the points c_i
   themselves (as ssm_fit_points does) resists every tangential motion, and pose components or
   modes that move the points mostly along the surface (a turn about a near-symmetry axis) then
   converge by a few percent per search. So: fit, project the fitted points onto the planes,
   y_i = x_i + omega (n_i . (c_i - x_i)) n_i + mu (the tangential part of c_i - x_i), fit again,
   `inner` times (or until the points move less than stop). With mu = 0 the fixed point is the
   point-to-plane least-squares fit (normal equations J^T N N^T (x - c) = 0 for any omega), each
   step costs no search, and omega = 1.5 over-relaxes the slow directions (the step is
   e <- (I - omega A) e, A's eigenvalues in (0, 1]: stable for omega < 2); mu = 0.25 keeps a
   quarter of the point-to-point pull, without which a turn about a near-symmetry axis of the
   shape (which the surface hardly determines) drifts with the modes. Measured on the test's
   bean (1 mm voxels, 642 landmarks, 9 degrees off): classic ASM (inner 1) ended 6.6 degrees
   off, inner 40 with mu 0.25 1.5 degrees, mu 0.5 2.7, at the same tolerance.
   inner = 1 is the classic ASM step (Cootes et al. 1995). */
static ssm_result fit_planes(const ssm_model *m, double *b, ssm_transform *pose, double *xn, ssm_fit_points_info *fi,
                             const ssm_fit_points_params *fp, fit_work *W, size_t N, int inner, double stop)
{
    const double omega = 1.5;
    const double mu = 0.25;
    double *y = W->tq;   /* the q-frame targets are not needed after the search */
    size_t i;
    int k;
    ssm_result sr = ssm_fit_points_ws(m, b, pose, xn, fi, NULL, W->tw, W->w, N, fp, W->ws, W->ws_bytes);
    for (k = 1; k < inner && (sr == SSM_OK || sr == SSM_ERR_NOCONVERGE); k++) {
        double mv = 0;
        for (i = 0; i < N; i++) {
            const double *c = W->tw + 3 * i, *n = W->nw + 3 * i, *x = xn + 3 * i;
            double e[3] = {c[0] - x[0], c[1] - x[1], c[2] - x[2]}, dn = n[0] * e[0] + n[1] * e[1] + n[2] * e[2];
            int a;
            for (a = 0; a < 3; a++) y[3 * i + a] = x[a] + omega * dn * n[a] + mu * (e[a] - dn * n[a]);
            W->q[3 * i] = x[0]; W->q[3 * i + 1] = x[1]; W->q[3 * i + 2] = x[2];
        }
        sr = ssm_fit_points_ws(m, b, pose, xn, fi, NULL, y, W->w, N, fp, W->ws, W->ws_bytes);
        for (i = 0; i < N; i++) {
            double dx = xn[3 * i] - W->q[3 * i], dy = xn[3 * i + 1] - W->q[3 * i + 1], dz = xn[3 * i + 2] - W->q[3 * i + 2];
            mv += sqrt(dx * dx + dy * dy + dz * dz);
        }
        if (mv / (double)N < stop) break;
    }
    return sr;
}

/* The ASM fit of model m (triangles tris, nt) to v: x (3N, world) out, b (m->n_modes) out. */
static int fit_run(const ssm_model *m, const uint32_t *tris, size_t nt, const fit_vol *v, const fit_opts *o,
                   double *x, double *b, fit_info *info, char *err, size_t en)
{
    size_t N = m->n_points, M = m->n_modes, i;
    int l, it, rc = -1, a;
    double h = min_spacing(v), t0 = cli_now(), *xn = NULL;
    float *field = NULL, *blur = NULL;
    fit_work W;
    ssm_fit_points_params fp;
    ssm_fit_points_info fi;
    ssm_transform pose;
    memset(&W, 0, sizeof W);
    memset(info, 0, sizeof *info);
    memset(&fi, 0, sizeof fi);
    memset(&pose, 0, sizeof pose);
    W.q = (double *)malloc(sizeof(double) * 3 * N); W.nw = (double *)malloc(sizeof(double) * 3 * N);
    W.nq = (double *)malloc(sizeof(double) * 3 * N); W.tq = (double *)malloc(sizeof(double) * 3 * N);
    W.tw = (double *)malloc(sizeof(double) * 3 * N); W.w = (double *)malloc(sizeof(double) * N);
    xn = (double *)malloc(sizeof(double) * 3 * N);
    W.ws_bytes = ssm_fit_points_workspace_size(N, M);
    W.ws = W.ws_bytes ? malloc(W.ws_bytes) : NULL;
    if (!W.q || !W.nw || !W.nq || !W.tq || !W.tw || !W.w || !xn || !W.ws) { snprintf(err, en, "out of memory"); goto done; }
    if (fit_init(m, v, o, x, err, en)) goto done;
    info->seconds_init = cli_now() - t0;
    memset(&fp, 0, sizeof fp);
    fp.pose = o->pose; fp.constraint = o->constraint; fp.k = o->k;
    info->levels = o->levels;
    for (l = 0; l < o->levels; l++) {
        double sigma, range;
        smesh_grid g;
        smesh_boundary_params bp;
        smesh_boundary_info bi;
        level_params(l, o->levels, h, &sigma, &range);
        memset(&g, 0, sizeof g);
        memset(&bp, 0, sizeof bp);
        for (a = 0; a < 3; a++) { g.dims[a] = v->dims[a]; g.spacing[a] = v->spacing[a]; }
        bp.range = range;
        if (o->image) {
            /* the edge map of this level: the image blurred by max(level sigma, --image-sigma),
               searched for its strongest derivative along the normal (the gradient of the
               Gaussian-smoothed image, Canny's edge strength, in the normal's direction) */
            double s_img = o->image_sigma < 0 ? h : o->image_sigma, s_l = sigma > s_img ? sigma : s_img;
            g.data = v->data; g.type = SMESH_F32;
            if (s_l > 0) {
                if (!blur) blur = (float *)malloc(sizeof(float) * v->n);
                if (!blur) { snprintf(err, en, "out of memory"); goto done; }
                memcpy(blur, v->data, sizeof(float) * v->n);
                smesh_blur_params gb;
                smesh_result br;
                memset(&gb, 0, sizeof gb);
                gb.sigma_mm = s_l; gb.edge = SMESH_EDGE_CLAMP;
                if ((br = smesh_blur(blur, v->dims, v->spacing, &gb, NULL)) != SMESH_OK) {
                    snprintf(err, en, "blur: %s", smesh_result_string(br)); goto done;
                }
                g.data = blur;
            }
            bp.mode = SMESH_BOUNDARY_EDGE;
            bp.polarity = (smesh_polarity)o->polarity;
        } else if (sigma > 0) {
            smesh_aa_params ap;
            smesh_result r;
            memset(&ap, 0, sizeof ap);
            ap.sigma_mm = sigma;
            if (field) smesh_free(field);
            field = NULL;
            r = smesh_antialias(&field, v->mask, v->dims, v->spacing, &ap, NULL);
            if (r != SMESH_OK) { field = NULL; snprintf(err, en, "blur: %s", smesh_result_string(r)); goto done; }
            g.data = field; g.type = SMESH_F32;
            bp.mode = SMESH_BOUNDARY_LEVEL; bp.level = 0.0;   /* antialias field: G * mask - 0.5 */
        } else {
            g.data = v->mask; g.type = SMESH_U8;
            bp.mode = SMESH_BOUNDARY_LABEL;
        }
        for (it = 0; it < o->max_iter; it++) {
            ssm_result sr;
            double move = 0;
            if (fit_search(v, &g, &bp, x, N, tris, nt, &W, &bi, err, en)) goto done;
            if (bi.found < 3) {
                snprintf(err, en, "no boundary within %.3g mm of the model's landmarks (%lu of %lu found): a better initial pose is needed",
                         range, (unsigned long)bi.found, (unsigned long)N);
                goto done;
            }
            sr = fit_planes(m, b, &pose, xn, &fi, &fp, &W, N, o->inner, 0.1 * o->tol * h);
            if (sr != SSM_OK && sr != SSM_ERR_NOCONVERGE) { snprintf(err, en, "pose and shape: %s", ssm_result_string(sr)); goto done; }
            for (i = 0; i < N; i++) {
                double dx = xn[3 * i] - x[3 * i], dy = xn[3 * i + 1] - x[3 * i + 1], dz = xn[3 * i + 2] - x[3 * i + 2];
                move += sqrt(dx * dx + dy * dy + dz * dz);
            }
            move /= (double)N;
            memcpy(x, xn, sizeof(double) * 3 * N);
            info->iterations[l]++; info->total_iterations++;
            info->last_move_mm = move;
            info->constrained = fi.constrained;
            info->rms_mm = fi.rms;
            if (getenv("SSM_FIT_TRACE"))
                fprintf(stderr, "ssm fit: level %d iteration %d: found %lu, move %.4g mm, rms %.4g mm, pose steps %d, %s\n", l + 1, it + 1,
                        (unsigned long)bi.found, move, fi.rms, fi.iterations, fi.constrained ? "constrained" : "free");
            if (move < o->tol * h * ldexp(1.0, o->levels - 1 - l)) { if (l == o->levels - 1) info->converged = 1; break; }
        }
        if (o->verbose) cli_progress("ssm fit: level %d/%d (sigma %.3g mm, range %.3g mm): %d iterations, last move %.3g mm\n", l + 1,
                     o->levels, sigma, range, info->iterations[l], info->last_move_mm);
        if (l == o->levels - 1) {   /* the residual against a fresh search at the finest level */
            double s = 0;
            if (fit_search(v, &g, &bp, x, N, tris, nt, &W, &bi, err, en)) goto done;
            for (i = 0; i < N; i++)
                if (W.w[i] > 0) {
                    double dx = W.tw[3 * i] - x[3 * i], dy = W.tw[3 * i + 1] - x[3 * i + 1], dz = W.tw[3 * i + 2] - x[3 * i + 2];
                    s += sqrt(dx * dx + dy * dy + dz * dz);
                }
            info->residual_mm = bi.found ? s / (double)bi.found : 0.0;
            info->found = (double)bi.found / (double)N;
        }
    }
    for (i = 0, info->mahalanobis = 0; i < M; i++)
        if (m->variances[i] > 0) info->mahalanobis += (double)b[i] * b[i] / m->variances[i];
    info->mahalanobis = sqrt(info->mahalanobis);
    info->scale = pose.s;
    memcpy(info->R, pose.R, sizeof info->R);
    memcpy(info->t, pose.t, sizeof info->t);
    info->seconds = cli_now() - t0;
    rc = 0;
done:
    fit_work_free(&W);
    free(xn);
    if (field) smesh_free(field);
    free(blur);
    return rc;
}

/* ---------------------------------------------------------------- command-line plumbing */
static int same_file(const char *a, const char *b)
{
    struct stat sa, sb;
    if (!strcmp(a, b)) return 1;
    return stat(a, &sa) == 0 && stat(b, &sb) == 0 && sa.st_dev == sb.st_dev && sa.st_ino == sb.st_ino;
}

static int parse_init(const char *s, int *init)
{
    if (!strcmp(s, "gmm")) *init = FIT_INIT_GMM;
    else if (!strcmp(s, "mean")) *init = FIT_INIT_MEAN;
    else { fprintf(stderr, "ssm: --init expects mean|gmm, got '%s'\n", s); return -1; }
    return 0;
}

static void fit_defaults(fit_opts *o)
{
    memset(o, 0, sizeof *o);
    o->init = FIT_INIT_GMM;
    o->pose = SSM_ALIGN_SIMILARITY;
    o->constraint = SSM_CONSTRAIN_BOX;
    o->k = 3;
    o->levels = 3;
    o->max_iter = 30;
    o->tol = 0.02;
    o->inner = 40;
    o->image_sigma = -1;   /* = the smallest spacing, set once the volume is read */
    o->polarity = SMESH_POLARITY_ANY;
}

/* Options shared by fit and segment; returns 1 if argv[*a] was one (consumed), 0 if not, -1 on
   a bad value. */
static int fit_option(int argc, char **argv, int *a, fit_opts *o, const char **model, const char **mesh)
{
    const char *s = argv[*a];
    const char *v = *a + 1 < argc ? argv[*a + 1] : NULL;
    size_t n;
    if (!strcmp(s, "--image")) { o->image = 1; if (o->init == FIT_INIT_GMM) o->init = FIT_INIT_MEAN; return 1; }
    if (strcmp(s, "--model") && strcmp(s, "--mesh") && strcmp(s, "--init") && strcmp(s, "--pose") && strcmp(s, "--constraint") &&
        strcmp(s, "--k") && strcmp(s, "--levels") && strcmp(s, "--iterations") && strcmp(s, "--init-offset") &&
        strcmp(s, "--image-sigma") && strcmp(s, "--polarity"))
        return 0;
    if (!v) { fprintf(stderr, "ssm: %s needs a value\n", s); return -1; }
    (*a)++;
    if (!strcmp(s, "--model")) *model = v;
    else if (!strcmp(s, "--mesh")) *mesh = v;
    else if (!strcmp(s, "--init")) return parse_init(v, &o->init) ? -1 : 1;
    else if (!strcmp(s, "--pose")) {
        if (!strcmp(v, "similarity")) o->pose = SSM_ALIGN_SIMILARITY;
        else if (!strcmp(v, "rigid")) o->pose = SSM_ALIGN_RIGID;
        else if (!strcmp(v, "translation")) o->pose = SSM_ALIGN_TRANSLATION;
        else { fprintf(stderr, "ssm: --pose expects similarity|rigid|translation, got '%s'\n", v); return -1; }
    } else if (!strcmp(s, "--constraint")) {
        if (!strcmp(v, "box")) o->constraint = SSM_CONSTRAIN_BOX;
        else if (!strcmp(v, "mahalanobis")) o->constraint = SSM_CONSTRAIN_MAHALANOBIS;
        else if (!strcmp(v, "none")) o->constraint = SSM_CONSTRAIN_NONE;
        else { fprintf(stderr, "ssm: --constraint expects box|mahalanobis|none, got '%s'\n", v); return -1; }
    } else if (!strcmp(s, "--k")) {
        if (cli_parse_double("--k", v, &o->k) || !(o->k > 0) || o->k > 100) { fprintf(stderr, "ssm: --k expects a number in (0, 100]\n"); return -1; }
    } else if (!strcmp(s, "--levels")) {
        if (cli_parse_size("--levels", v, &n, 1, FIT_MAX_LEVELS)) return -1;
        o->levels = (int)n;
    } else if (!strcmp(s, "--image-sigma")) {
        if (cli_parse_double("--image-sigma", v, &o->image_sigma) || !(o->image_sigma >= 0) || o->image_sigma > 100) {
            fprintf(stderr, "ssm: --image-sigma expects mm in [0, 100]\n"); return -1;
        }
    } else if (!strcmp(s, "--polarity")) {
        if (!strcmp(v, "any")) o->polarity = SMESH_POLARITY_ANY;
        else if (!strcmp(v, "bright-inside")) o->polarity = SMESH_POLARITY_INSIDE_HIGH;
        else if (!strcmp(v, "dark-inside")) o->polarity = SMESH_POLARITY_INSIDE_LOW;
        else { fprintf(stderr, "ssm: --polarity expects any|bright-inside|dark-inside, got '%s'\n", v); return -1; }
    } else if (!strcmp(s, "--iterations")) {
        if (cli_parse_size("--iterations", v, &n, 1, 10000)) return -1;
        o->max_iter = (int)n;
    } else if (!strcmp(s, "--init-offset")) {
        char *e;
        int k;
        const char *p = v;
        for (k = 0; k < 3; k++) {
            o->offset[k] = strtod(p, &e);
            if (e == p || !isfinite(o->offset[k]) || (k < 2 && *e != ',') || (k == 2 && *e)) {
                fprintf(stderr, "ssm: --init-offset expects DX,DY,DZ in mm, got '%s'\n", v); return -1;
            }
            p = e + 1;
        }
    }
    return 1;
}

/* The model and the triangles of its points: --mesh, else mean.vtk beside the model (ssm build
   writes one). -1 after a message. */
static int load_model_mesh(const char *cmd, const char *model, const char *mesh, ssm_model *m, uint32_t **tris, size_t *nt)
{
    char path[4096];
    sio_mesh sm;
    sio_error e;
    ssm_result r;
    struct stat st;
    memset(&sm, 0, sizeof sm);
    memset(&e, 0, sizeof e);
    *tris = NULL; *nt = 0;
    if (stat(model, &st) == 0 && S_ISDIR(st.st_mode)) { fprintf(stderr, "ssm %s: %s: is a directory, not a model file\n", cmd, model); return -1; }
    r = ssm_model_load_file(m, model, NULL);
    if (r != SSM_OK) { fprintf(stderr, "ssm %s: %s: %s\n", cmd, model, ssm_result_string(r)); return -1; }
    if (m->n_modes == 0) { fprintf(stderr, "ssm %s: %s: the model has no modes\n", cmd, model); return -1; }
    if (!mesh) {
        const char *sl = strrchr(model, '/');
        size_t dl = sl ? (size_t)(sl - model) : 0;
        if (dl + 10 >= sizeof path) { fprintf(stderr, "ssm %s: %s: path too long\n", cmd, model); return -1; }
        if (sl) { memcpy(path, model, dl); path[dl] = 0; strcat(path, "/mean.vtk"); }
        else strcpy(path, "mean.vtk");
        if (stat(path, &st) != 0) {
            fprintf(stderr, "ssm %s: %s: needs the triangles of the model's points: --mesh MESH (any mesh in the model's "
                            "correspondence; %s does not exist)\n", cmd, model, path);
            return -1;
        }
        mesh = path;
    }
    if (sio_read_mesh_file(&sm, mesh, &e) != SIO_OK) { fprintf(stderr, "ssm %s: %s: %s\n", cmd, mesh, e.msg); return -1; }
    if (sm.nv != m->n_points || sm.nt == 0) {
        fprintf(stderr, "ssm %s: %s: has %lu points and %lu triangles, the model %lu points (a mesh in the model's correspondence is needed)\n",
                cmd, mesh, (unsigned long)sm.nv, (unsigned long)sm.nt, (unsigned long)m->n_points);
        sio_mesh_free(&sm);
        return -1;
    }
    *tris = (uint32_t *)malloc(sizeof(uint32_t) * 3 * sm.nt);
    if (!*tris) { sio_mesh_free(&sm); fprintf(stderr, "ssm %s: out of memory\n", cmd); return -1; }
    memcpy(*tris, sm.t, sizeof(uint32_t) * 3 * sm.nt);
    *nt = sm.nt;
    sio_mesh_free(&sm);
    return 0;
}

/* Voxelises the closed mesh x (world) onto v's grid (labels: v->n bytes, 0/1). */
static int voxelise_on(const fit_vol *v, const double *x, size_t N, const uint32_t *tris, size_t nt, uint8_t *labels,
                       char *err, size_t en)
{
    double *q = (double *)malloc(sizeof(double) * 3 * N);
    synth_real org[3] = {0, 0, 0}, sp[3];
    synth_result r;
    int a;
    if (!q) { snprintf(err, en, "out of memory"); return -1; }
    to_q(v, x, q, N);
    for (a = 0; a < 3; a++) sp[a] = (synth_real)v->spacing[a];
    r = synth_voxelize(labels, v->dims, org, sp, q, N, tris, nt);
    free(q);
    if (r != SYNTH_OK) { snprintf(err, en, "voxelisation: %s", synth_result_string(r)); return -1; }
    return 0;
}

static void print_fit_json(const char *in, const char *out, const ssm_model *m, const fit_opts *o, const double *b,
                           const fit_info *fi)
{
    size_t j;
    int l;
    printf("{\"input\": "); cli_json_string(stdout, in);
    printf(", \"output\": "); cli_json_string(stdout, out);
    printf(", \"points\": %lu, \"modes\": %lu, \"init\": \"%s\", \"search\": \"%s\", \"levels\": %d, \"iterations\": [",
           (unsigned long)m->n_points, (unsigned long)m->n_modes, o->init == FIT_INIT_GMM ? "gmm" : "mean",
           o->image ? "edge" : "label", fi->levels);
    for (l = 0; l < fi->levels; l++) printf("%s%d", l ? ", " : "", fi->iterations[l]);
    printf("]");
    if (o->image)
        printf(", \"image_sigma_mm\": %.6g, \"polarity\": \"%s\"", o->image_sigma,
               o->polarity == SMESH_POLARITY_INSIDE_HIGH ? "bright-inside" : o->polarity == SMESH_POLARITY_INSIDE_LOW ? "dark-inside" : "any");
    printf(", \"iterations_total\": %d, \"converged\": %s, \"last_move_mm\": %.6g, \"residual_mm\": %.6g, \"rms_mm\": %.6g, "
           "\"found_fraction\": %.6g, \"constraint\": \"%s\", \"k\": %.6g, \"constrained\": %s, \"mahalanobis\": %.6g, \"b\": [",
           fi->total_iterations, fi->converged ? "true" : "false", fi->last_move_mm, fi->residual_mm, fi->rms_mm, fi->found,
           o->constraint == SSM_CONSTRAIN_BOX ? "box" : o->constraint == SSM_CONSTRAIN_MAHALANOBIS ? "mahalanobis" : "none", o->k,
           fi->constrained ? "true" : "false", fi->mahalanobis);
    for (j = 0; j < m->n_modes; j++) printf("%s%.10g", j ? ", " : "", b[j]);
    printf("], \"b_sd\": [");
    for (j = 0; j < m->n_modes; j++) printf("%s%.6g", j ? ", " : "", m->variances[j] > 0 ? b[j] / sqrt(m->variances[j]) : 0.0);
    printf("], \"scale\": %.10g, \"rotation\": [", fi->scale);
    for (j = 0; j < 9; j++) printf("%s%.10g", j ? ", " : "", fi->R[j]);
    printf("], \"translation\": [%.10g, %.10g, %.10g], \"seconds\": %.4g, \"seconds_init\": %.4g}\n", fi->t[0], fi->t[1], fi->t[2],
           fi->seconds, fi->seconds_init);
}

/* ssm fit and ssm segment: one input, one output. */
static int fit_command(const char *cmd, int segment, int argc, char **argv)
{
    fit_opts o;
    const char *model = NULL, *mesh = NULL, *out = NULL, *in = NULL;
    ssm_model m;
    uint32_t *tris = NULL;
    size_t nt = 0;
    fit_vol v;
    fit_info fi;
    double *x = NULL, *b = NULL;
    uint8_t *lab = NULL;
    char err[512];
    int a, rc = CLI_EFAIL, r;
    fit_defaults(&o);
    o.verbose = 1;
    memset(&m, 0, sizeof m);
    memset(&v, 0, sizeof v);
    for (a = 0; a < argc; a++) {
        if (!strcmp(argv[a], "--quiet")) continue;
        if (!strcmp(argv[a], "--help")) goto usage;
        r = fit_option(argc, argv, &a, &o, &model, &mesh);
        if (r < 0) goto usage;
        if (r) continue;
        if (!strcmp(argv[a], "--out")) { if (a + 1 >= argc) { fprintf(stderr, "ssm %s: --out needs a value\n", cmd); goto usage; } out = argv[++a]; }
        else if (argv[a][0] == '-' && argv[a][1]) { fprintf(stderr, "ssm %s: unknown option %s\n", cmd, argv[a]); goto usage; }
        else if (in) { fprintf(stderr, "ssm %s: one INPUT volume, got %s and %s\n", cmd, in, argv[a]); goto usage; }
        else in = argv[a];
    }
    if (!model || !out || !in) { fprintf(stderr, "ssm %s: --model MODEL, --out %s and an INPUT volume are required\n", cmd, segment ? "LABEL" : "MESH"); goto usage; }
    if (same_file(out, in) || same_file(out, model) || (mesh && same_file(out, mesh))) {
        fprintf(stderr, "ssm %s: %s: the output would overwrite an input\n", cmd, out); goto done;
    }
    if (load_model_mesh(cmd, model, mesh, &m, &tris, &nt)) goto done;
    if (fit_vol_load(cmd, in, o.image, &v)) goto done;
    if (o.image && o.image_sigma < 0) o.image_sigma = min_spacing(&v);   /* the default: one voxel */
    x = (double *)malloc(sizeof(double) * 3 * m.n_points);
    b = (double *)calloc(m.n_modes, sizeof(double));
    if (!x || !b) { fprintf(stderr, "ssm %s: out of memory\n", cmd); goto done; }
    if (fit_run(&m, tris, nt, &v, &o, x, b, &fi, err, sizeof err)) { fprintf(stderr, "ssm %s: %s: %s\n", cmd, in, err); goto done; }
    if (!segment) {
        if (cli_write_surface(cmd, out, x, m.n_points, tris, nt)) goto done;
    } else {
        sio_volume ov;
        sio_error e;
        size_t i;
        lab = (uint8_t *)malloc(v.n);
        if (!lab) { fprintf(stderr, "ssm segment: out of memory\n"); goto done; }
        if (voxelise_on(&v, x, m.n_points, tris, nt, lab, err, sizeof err)) { fprintf(stderr, "ssm segment: %s: %s\n", in, err); goto done; }
        memset(&ov, 0, sizeof ov);
        memset(&e, 0, sizeof e);
        ov.nx = v.dims[0]; ov.ny = v.dims[1]; ov.nz = v.dims[2];
        memcpy(ov.spacing, v.spacing, sizeof ov.spacing); memcpy(ov.origin, v.origin, sizeof ov.origin);
        memcpy(ov.direction, v.D, sizeof ov.direction);
        ov.data = v.data;   /* reused: the input's samples are no longer needed */
        for (i = 0; i < v.n; i++) ov.data[i] = lab[i];
        if (sio_write_nifti_file(out, &ov, 2, 1, &e) != SIO_OK) { fprintf(stderr, "ssm segment: %s: %s\n", out, e.msg); goto done; }
    }
    cli_progress("ssm %s: %s -> %s: %d iterations, residual %.3g mm, %s, %.3g s\n", cmd, in, out, fi.total_iterations,
                 fi.residual_mm, fi.constrained ? "constraint active" : "within the constraint", fi.seconds);
    print_fit_json(in, out, &m, &o, b, &fi);
    rc = CLI_OK;
    goto done;
usage:
    fprintf(stderr, "usage: ssm %s --model MODEL [--mesh MESH] [--init gmm|mean] [--pose similarity|rigid|translation]\n"
                    "       [--constraint box|mahalanobis|none] [--k K] [--levels L] [--iterations N] [--init-offset DX,DY,DZ]%s\n"
                    "       --out %s INPUT\n"
                    "  MESH: the triangles of the model's points (default: mean.vtk beside MODEL, as ssm build writes it);\n"
                    "  INPUT: a label volume (non-zero = the object)%s. Prints a JSON record (b, pose, iterations,\n"
                    "  residual, whether the constraint |b_m| <= K sqrt(lambda_m) (or the Mahalanobis bound K) is active).\n",
            cmd, "\n       [--image [--image-sigma MM] [--polarity any|bright-inside|dark-inside]]", segment ? "LABEL.nii.gz" : "MESH",
            segment ? ", or a grey-level image with --image; the fitted mesh is voxelised onto its grid"
                    : ", or a grey-level image with --image (edges of the image blurred by --image-sigma,\n"
                      "  default the smallest spacing, at least; --polarity: the edge's sign, default any)");
    rc = CLI_EUSAGE;
done:
    ssm_model_free(&m);
    fit_vol_free(&v);
    free(tris); free(x); free(b); free(lab);
    return rc;
}

int cmd_fit(int argc, char **argv) { return fit_command("fit", 0, argc, argv); }
int cmd_segment(int argc, char **argv) { return fit_command("segment", 1, argc, argv); }

/* ---------------------------------------------------------------- Dice, surface distances */
/* Symmetric surface distances of two triangle meshes (world): mean over both vertex sets of the
   distance to the other surface, and the Hausdorff distance (the larger of the two maxima). */
static int surface_distances(const double *pa, size_t na, const uint32_t *ta, size_t nta, const double *pb, size_t nb,
                             const uint32_t *tb, size_t ntb, double *mean, double *haus)
{
    double m1, x1, m2, x2;
    if (smesh_surface_distance(&m1, &x1, pa, na, pb, nb, tb, ntb, NULL) != SMESH_OK) return -1;
    if (smesh_surface_distance(&m2, &x2, pb, nb, pa, na, ta, nta, NULL) != SMESH_OK) return -1;
    *mean = (m1 * (double)na + m2 * (double)nb) / (double)(na + nb);
    *haus = x1 > x2 ? x1 : x2;
    return 0;
}

/* Marching cubes of a 0/1 mask on v's grid, in world coordinates (orientation irrelevant here). */
static int mask_surface(const fit_vol *v, const uint8_t *mask, double **pts, size_t *np, uint32_t **tris, size_t *nt)
{
    smesh_grid g;
    smesh_trimesh tm;
    size_t i;
    int a;
    memset(&g, 0, sizeof g);
    g.data = mask; g.type = SMESH_U8;
    for (a = 0; a < 3; a++) { g.dims[a] = v->dims[a]; g.spacing[a] = v->spacing[a]; }
    memset(&tm, 0, sizeof tm);
    if (smesh_mc(&tm, &g, NULL, NULL) != SMESH_OK) return -1;
    *pts = (double *)malloc(sizeof(double) * 3 * tm.n_points);
    *tris = (uint32_t *)malloc(sizeof(uint32_t) * 3 * tm.n_tris);
    if (!*pts || !*tris) { free(*pts); free(*tris); *pts = NULL; *tris = NULL; smesh_trimesh_free(&tm); return -1; }
    for (i = 0; i < 3 * tm.n_points; i++) (*pts)[i] = (double)tm.points[i];
    memcpy(*tris, tm.tris, sizeof(uint32_t) * 3 * tm.n_tris);
    *np = tm.n_points; *nt = tm.n_tris;
    smesh_trimesh_free(&tm);
    cli_frame_to_world(*pts, *np, v->origin, v->D);
    return 0;
}

static double dice_of(const uint8_t *a, const uint8_t *b, size_t n)
{
    size_t i, na = 0, nb = 0, nab = 0;
    for (i = 0; i < n; i++) { na += a[i] != 0; nb += b[i] != 0; nab += a[i] && b[i]; }
    return na + nb ? 2.0 * (double)nab / (double)(na + nb) : 1.0;
}

static int same_grid(const fit_vol *a, const fit_vol *b, char *why, size_t n)
{
    int k;
    if (a->dims[0] != b->dims[0] || a->dims[1] != b->dims[1] || a->dims[2] != b->dims[2]) {
        snprintf(why, n, "grids differ: %lux%lux%lu and %lux%lux%lu voxels", (unsigned long)a->dims[0], (unsigned long)a->dims[1],
                 (unsigned long)a->dims[2], (unsigned long)b->dims[0], (unsigned long)b->dims[1], (unsigned long)b->dims[2]);
        return 0;
    }
    for (k = 0; k < 3; k++)
        if (fabs(a->spacing[k] - b->spacing[k]) > 1e-6 * a->spacing[k] || fabs(a->origin[k] - b->origin[k]) > 1e-4 * a->spacing[k]) {
            snprintf(why, n, "grids differ in spacing or origin (axis %d: spacing %g and %g, origin %g and %g)", k, a->spacing[k],
                     b->spacing[k], a->origin[k], b->origin[k]);
            return 0;
        }
    for (k = 0; k < 9; k++)
        if (fabs(a->D[k] - b->D[k]) > 1e-5) { snprintf(why, n, "grids differ in direction"); return 0; }
    return 1;
}

int cmd_dice(int argc, char **argv)
{
    const char *f[2] = {NULL, NULL};
    int a, nf = 0, surf = 0, rc = CLI_EFAIL;
    fit_vol v[2];
    char why[256];
    double d;
    memset(v, 0, sizeof v);
    for (a = 0; a < argc; a++) {
        if (!strcmp(argv[a], "--quiet")) continue;
        else if (!strcmp(argv[a], "--surface")) surf = 1;
        else if (!strcmp(argv[a], "--help")) goto usage;
        else if (argv[a][0] == '-' && argv[a][1]) { fprintf(stderr, "ssm dice: unknown option %s\n", argv[a]); goto usage; }
        else if (nf < 2) f[nf++] = argv[a];
        else { fprintf(stderr, "ssm dice: two label volumes, got a third: %s\n", argv[a]); goto usage; }
    }
    if (nf != 2) { fprintf(stderr, "ssm dice: needs two label volumes A B\n"); goto usage; }
    if (fit_vol_load("dice", f[0], 0, &v[0]) || fit_vol_load("dice", f[1], 0, &v[1])) goto done;
    if (!same_grid(&v[0], &v[1], why, sizeof why)) { fprintf(stderr, "ssm dice: %s, %s: %s\n", f[0], f[1], why); goto done; }
    d = dice_of(v[0].mask, v[1].mask, v[0].n);
    printf("{\"a\": "); cli_json_string(stdout, f[0]);
    printf(", \"b\": "); cli_json_string(stdout, f[1]);
    printf(", \"voxels_a\": %lu, \"voxels_b\": %lu, \"dice\": %.10g", (unsigned long)v[0].fg, (unsigned long)v[1].fg, d);
    if (surf) {
        double *pa = NULL, *pb = NULL, mean = 0, haus = 0;
        uint32_t *ta = NULL, *tb = NULL;
        size_t na = 0, nb = 0, nta = 0, ntb = 0;
        int ok = !mask_surface(&v[0], v[0].mask, &pa, &na, &ta, &nta) && !mask_surface(&v[1], v[1].mask, &pb, &nb, &tb, &ntb) &&
                 !surface_distances(pa, na, ta, nta, pb, nb, tb, ntb, &mean, &haus);
        free(pa); free(pb); free(ta); free(tb);
        if (!ok) { printf("}\n"); fprintf(stderr, "ssm dice: surface distances failed (out of memory)\n"); goto done; }
        printf(", \"mean_surface_mm\": %.6g, \"hausdorff_mm\": %.6g", mean, haus);
    }
    printf("}\n");
    rc = CLI_OK;
    goto done;
usage:
    fprintf(stderr, "usage: ssm dice [--surface] A B   Dice 2|A and B| / (|A| + |B|) of two label volumes on one grid (non-zero =\n"
                    "       the object); --surface adds the symmetric mean and Hausdorff distance of their marching-cubes surfaces (mm)\n");
    rc = CLI_EUSAGE;
done:
    fit_vol_free(&v[0]); fit_vol_free(&v[1]);
    return rc;
}

/* ---------------------------------------------------------------- ssm eval --segment DIR */
static int find_label(const char *dir, const char *shape, char *path, size_t n)
{
    static const char *const ext[] = {".nii.gz", ".nii", ".nrrd", ".nhdr", ".mhd"};
    char name[512];
    size_t e;
    struct stat st;
    cli_basename_noext(name, sizeof name, shape);
    for (e = 0; e < sizeof ext / sizeof ext[0]; e++)
        if (!cli_join(path, n, dir, name, ext[e]) && stat(path, &st) == 0 && S_ISREG(st.st_mode)) return 0;
    return -1;
}

typedef struct seg_case { double dice, mean_mm, haus_mm, seconds, residual; int iterations, converged, constrained; size_t modes; int ok; } seg_case;

/* Leave-one-out segmentation of case i: the model of the other shapes fitted to case i's label
   volume, Dice and surface distances against that label. */
static int segment_case(const double *X, size_t K, size_t N, size_t i, const uint32_t *tris, size_t nt, const char *label,
                        const fit_opts *o, seg_case *sc, char *err, size_t en)
{
    double *Y = (double *)malloc(sizeof(double) * 3 * N * (K - 1)), *x = NULL, *b = NULL, *ps = NULL;
    uint8_t *lab = NULL;
    uint32_t *ts = NULL;
    size_t k, r, np = 0, nts = 0;
    ssm_model m;
    ssm_fit_params fp;
    ssm_result sr;
    fit_vol v;
    fit_info fi;
    int rc = -1;
    memset(&m, 0, sizeof m);
    memset(&v, 0, sizeof v);
    memset(sc, 0, sizeof *sc);
    if (!Y) { snprintf(err, en, "out of memory"); return -1; }
    for (k = 0, r = 0; k < K; k++) if (k != i) memcpy(Y + 3 * N * r++, X + 3 * N * k, sizeof(double) * 3 * N);
    memset(&fp, 0, sizeof fp);
    fp.mode_rule = SSM_MODES_VARIANCE; fp.variance_fraction = 0.98;   /* as ssm model */
    sr = ssm_model_fit(&m, NULL, NULL, Y, K - 1, N, &fp, NULL);
    free(Y);
    if (sr != SSM_OK) { snprintf(err, en, "model of the other shapes: %s", ssm_result_string(sr)); return -1; }
    if (m.n_modes == 0) { snprintf(err, en, "the model of the other shapes has no modes"); goto done; }
    if (fit_vol_load("eval", label, 0, &v)) { snprintf(err, en, "cannot read the label volume"); goto done; }
    x = (double *)malloc(sizeof(double) * 3 * N);
    b = (double *)calloc(m.n_modes, sizeof(double));
    lab = (uint8_t *)malloc(v.n);
    if (!x || !b || !lab) { snprintf(err, en, "out of memory"); goto done; }
    if (fit_run(&m, tris, nt, &v, o, x, b, &fi, err, en)) goto done;
    if (voxelise_on(&v, x, N, tris, nt, lab, err, en)) goto done;
    sc->dice = dice_of(lab, v.mask, v.n);
    if (mask_surface(&v, v.mask, &ps, &np, &ts, &nts) || surface_distances(x, N, tris, nt, ps, np, ts, nts, &sc->mean_mm, &sc->haus_mm)) {
        snprintf(err, en, "surface distances failed"); goto done;
    }
    sc->seconds = fi.seconds; sc->iterations = fi.total_iterations; sc->converged = fi.converged;
    sc->constrained = fi.constrained; sc->modes = m.n_modes; sc->residual = fi.residual_mm; sc->ok = 1;
    rc = 0;
done:
    ssm_model_free(&m);
    fit_vol_free(&v);
    free(x); free(b); free(lab); free(ps); free(ts);
    return rc;
}

int cli_eval_segment(int nf, char **files, const char *dir, const char *init, int json)
{
    double *X = NULL;
    uint32_t *tris = NULL;
    size_t N = 0, nt = 0, K = (size_t)nf, i, nok = 0;
    seg_case *sc = NULL;
    fit_opts o;
    char label[4096], err[512];
    double sd = 0, sm = 0, sh = 0, ss = 0, sd2 = 0;
    int rc = CLI_EFAIL;
    struct stat st;
    fit_defaults(&o);
    if (init && parse_init(init, &o.init)) return CLI_EUSAGE;
    if (K < 3) { fprintf(stderr, "ssm eval: --segment needs at least 3 shapes (a model of the others per case), got %d\n", nf); return CLI_EUSAGE; }
    if (stat(dir, &st) != 0 || !S_ISDIR(st.st_mode)) { fprintf(stderr, "ssm eval: --segment %s: not a directory\n", dir); return CLI_EFAIL; }
    for (i = 0; i < K; i++)
        if (find_label(dir, files[i], label, sizeof label)) {
            char name[512];
            cli_basename_noext(name, sizeof name, files[i]);
            fprintf(stderr, "ssm eval: --segment %s: no label volume for %s (looked for %s/%s.nii.gz, .nii, .nrrd, .nhdr, .mhd)\n", dir,
                    files[i], dir, name);
            return CLI_EFAIL;
        }
    if (cli_load_shapes("eval", nf, files, &X, &N, &tris, &nt)) return CLI_EFAIL;
    if (!tris || nt == 0) { fprintf(stderr, "ssm eval: --segment: %s has no triangles (a surface is needed to fit)\n", files[0]); goto done; }
    sc = (seg_case *)calloc(K, sizeof *sc);
    if (!sc) { fprintf(stderr, "ssm eval: out of memory\n"); goto done; }
    for (i = 0; i < K; i++) {
        find_label(dir, files[i], label, sizeof label);
        cli_progress("ssm eval: segment %lu/%lu %s\n", (unsigned long)i + 1, (unsigned long)K, label);
        if (segment_case(X, K, N, i, tris, nt, label, &o, &sc[i], err, sizeof err)) {
            fprintf(stderr, "ssm eval: %s: %s\n", label, err);
            continue;
        }
        nok++;
        sd += sc[i].dice; sd2 += sc[i].dice * sc[i].dice; sm += sc[i].mean_mm; sh += sc[i].haus_mm; ss += sc[i].seconds;
    }
    {
        double n = nok ? (double)nok : 1.0, var = nok > 1 ? (sd2 - sd * sd / n) / (n - 1) : 0.0;
        if (json) {
            printf("{\n  \"segment\": "); cli_json_string(stdout, dir);
            printf(",\n  \"shapes\": %lu,\n  \"points\": %lu,\n  \"init\": \"%s\",\n  \"protocol\": \"leave-one-out: the model of the other "
                   "shapes (similarity GPA, 98%% of the variance) fitted to the left-out label volume (ssm fit defaults), voxelised on its grid\",\n"
                   "  \"cases\": [\n", (unsigned long)K, (unsigned long)N, o.init == FIT_INIT_GMM ? "gmm" : "mean");
            for (i = 0; i < K; i++) {
                printf("    {\"shape\": "); cli_json_string(stdout, files[i]);
                if (sc[i].ok)
                    printf(", \"modes\": %lu, \"dice\": %.6g, \"mean_mm\": %.6g, \"hausdorff_mm\": %.6g, \"iterations\": %d, \"converged\": %s, "
                           "\"constrained\": %s, \"residual_mm\": %.6g, \"seconds\": %.4g}%s\n", (unsigned long)sc[i].modes, sc[i].dice,
                           sc[i].mean_mm, sc[i].haus_mm, sc[i].iterations, sc[i].converged ? "true" : "false",
                           sc[i].constrained ? "true" : "false", sc[i].residual, sc[i].seconds, i + 1 < K ? "," : "");
                else printf(", \"error\": true}%s\n", i + 1 < K ? "," : "");
            }
            printf("  ],\n  \"failed\": %lu,\n  \"dice_mean\": %.6g,\n  \"dice_sd\": %.6g,\n  \"mean_mm_mean\": %.6g,\n  \"hausdorff_mm_mean\": %.6g,\n"
                   "  \"seconds_mean\": %.4g\n}\n", (unsigned long)(K - nok), sd / n, sqrt(var > 0 ? var : 0), sm / n, sh / n, ss / n);
        } else {
            printf("# leave-one-out segmentation: %lu shapes of %lu points, labels in %s, init %s\n", (unsigned long)K, (unsigned long)N, dir,
                   o.init == FIT_INIT_GMM ? "gmm" : "mean");
            printf("%-28s %5s %8s %9s %9s %5s %5s %8s\n", "case", "modes", "dice", "mean_mm", "haus_mm", "iter", "box", "seconds");
            for (i = 0; i < K; i++) {
                char name[512];
                cli_basename_noext(name, sizeof name, files[i]);
                if (sc[i].ok)
                    printf("%-28s %5lu %8.4f %9.3f %9.3f %5d %5s %8.3f\n", name, (unsigned long)sc[i].modes, sc[i].dice, sc[i].mean_mm,
                           sc[i].haus_mm, sc[i].iterations, sc[i].constrained ? "yes" : "no", sc[i].seconds);
                else printf("%-28s failed\n", name);
            }
            printf("%-28s %5s %8.4f %9.3f %9.3f %5s %5s %8.3f   (dice sd %.4f, %lu failed)\n", "mean", "", sd / n, sm / n, sh / n, "", "",
                   ss / n, sqrt(var > 0 ? var : 0), (unsigned long)(K - nok));
        }
    }
    rc = nok == K ? CLI_OK : CLI_EFAIL;
done:
    free(X); free(tris); free(sc);
    return rc;
}
