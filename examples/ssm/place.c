/* Placement shared by every correspondence method of the ssm tool (gadsm, nicp, naive):
   the template's points posed on a subject's surface points before any non-rigid step.
   Measurement hooks (environment; for ground-truth experiments, not for users):
     SSM_PLACE_ORACLE="16 numbers"  that 4x4 transform instead of any placement (a known pose:
                                    isolates what the later stages do from placement errors);
     SSM_PLACE_MODEL (0 affine, 1 scaled, 2 similarity), SSM_PLACE_SCORE (0 chamfer,
     1 GMM objective), SSM_PLACE_PRIOR, SSM_PLACE_MAXROT, SSM_PLACE_POINTS, SSM_PLACE_SCREEN:
                                    gmmreg_place_params fields, for tuning runs;
     SSM_ROBUST=1 (gadsm)           cli_place_robust after the placement and turn search
                                    (SSM_ROBUST_ITERS, SSM_ROBUST_C, SSM_ROBUST_FLOOR);
     SSM_TURN_RANGE, SSM_TURN_POSW  gmmreg_turn_params range_deg (default 25; <= 0 or > 180:
                                    no turn search) and position_weight (default 0.6; 0: off). */
#define _POSIX_C_SOURCE 200809L
#include "cli.h"
#include "gmm_reg.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>

static double env_num(const char *k, double def)
{
    const char *s = getenv(k);
    return s && *s ? atof(s) : def;
}

int cli_place(cli_place_result *res, const double *mv, size_t m, const double *fx, size_t n, int mode,
              char *err, size_t en)
{
    gmmreg_result r;
    size_t i;
    memset(res, 0, sizeof *res);
    for (i = 0; i < 16; i++) res->T[i] = i % 5 == 0;
    if (getenv("SSM_PLACE_ORACLE")) {
        const char *q = getenv("SSM_PLACE_ORACLE"); char *e2;
        for (i = 0; i < 16; i++) { res->T[i] = strtod(q, &e2); q = e2; }
        snprintf(res->desc, sizeof res->desc, "oracle");
        return 0;
    }
    if (mode == CLI_PLACE_SIMILARITY) {
        /* shapekit 0.2: GMM-L2 similarity from the identity on 1500-point grid subsets */
        static const double sc[4] = {1.0, 0.5, 0.3, 0.2};
        gmmreg_gmm_params gp;
        gmmreg_gmm_info gi;
        size_t na, nb;
        double *ga = cli_grid_subset_points(mv, m, 1500, &na), *gb = cli_grid_subset_points(fx, n, 1500, &nb);
        if (!ga || !gb) { free(ga); free(gb); snprintf(err, en, "out of memory"); return -1; }
        memset(&gp, 0, sizeof gp);
        gp.model = GMMREG_SIMILARITY; gp.dim = 3; gp.scales = sc; gp.nscales = 4;
        r = gmmreg_gmm(res->T, ga, na, gb, nb, &gp, &gi, NULL);
        free(ga); free(gb);
        snprintf(res->desc, sizeof res->desc, "gmm-similarity");
        res->starts = 1; res->affine = 0;
    } else {
        gmmreg_place_params pp;
        gmmreg_place_info pi;
        memset(&pp, 0, sizeof pp);
        memset(&pi, 0, sizeof pi);
        pp.model = mode == CLI_PLACE_MULTI_SIMILARITY ? GMMREG_PLACE_SIMILARITY : (gmmreg_place_model)(int)env_num("SSM_PLACE_MODEL", GMMREG_PLACE_SCALED);
        pp.score = (gmmreg_place_score)(int)env_num("SSM_PLACE_SCORE", 0);
        pp.prior_deg = env_num("SSM_PLACE_PRIOR", 0);
        pp.max_rotation_deg = env_num("SSM_PLACE_MAXROT", 0);
        pp.points = (size_t)env_num("SSM_PLACE_POINTS", 0);
        pp.screen_points = (size_t)env_num("SSM_PLACE_SCREEN", 0);
        r = gmmreg_place(res->T, mv, m, fx, n, &pp, &pi, NULL);
        if (r == GMMREG_OK) {
            res->starts = pi.n_starts; res->chosen = pi.chosen; res->affine = pi.affine;
            res->rotation_deg = pi.rotation_deg; res->chamfer = pi.chamfer;
            for (i = 0; i < (size_t)pi.n_starts && i < 8; i++) { res->start_deg[i] = pi.start_deg[i]; res->score[i] = pi.score[i]; }
        }
        snprintf(res->desc, sizeof res->desc, "multistart-%s", !pi.affine ? "similarity" : pp.model == GMMREG_PLACE_SCALED ? "scaled" : "affine");
        if (r != GMMREG_OK && r != GMMREG_ERR_NOMEM && r != GMMREG_ERR_NONFINITE && r != GMMREG_ERR_ARG) {
            /* every start failed (seen once in 80 real adrenal registrations: "no progress"):
               the single-start similarity of shapekit 0.2 instead, said so in qc.json */
            if (cli_place(res, mv, m, fx, n, CLI_PLACE_SIMILARITY, err, en) == 0) {
                snprintf(res->desc, sizeof res->desc, "gmm-similarity-fallback");
                return 0;
            }
        }
    }
    if (r != GMMREG_OK) { snprintf(err, en, "placement: %s", gmmreg_result_string(r)); return -1; }
    return 0;
}

size_t cli_place_json(char *buf, size_t n, const cli_place_result *r)
{
    size_t k = 0;
    int i;
#define CLI__PUT(...) do { int w_ = snprintf(buf + k, k < n ? n - k : 0, __VA_ARGS__); if (w_ > 0) k += (size_t)w_; if (k > n) k = n; } while (0)
    CLI__PUT(", \"placement_starts\": %d, \"placement_chosen\": %d, \"placement_rotation_deg\": %.4g, "
             "\"placement_chamfer_mm\": %.4g, \"placement_turn_deg\": %.4g, \"placement_start_deg\": [", r->starts, r->chosen, r->rotation_deg, r->chamfer, r->turn_deg);
    for (i = 0; i < r->starts && i < 8; i++) CLI__PUT("%s%.4g", i ? ", " : "", r->start_deg[i]);
    CLI__PUT("], \"placement_score\": [");
    for (i = 0; i < r->starts && i < 8; i++) CLI__PUT("%s%.6g", i ? ", " : "", r->score[i] < 1e300 ? r->score[i] : -1.0);
    CLI__PUT("], \"placement_matrix\": [");
    for (i = 0; i < 16; i++) CLI__PUT("%s%.9g", i ? ", " : "", r->T[i]);
    CLI__PUT("]");
#undef CLI__PUT
    return k;
}

/* ---------------------------------------------------------------- curvature-guided turn */
/* rotation by deg degrees about the unit axis a (cli_place_robust's steps) */
static void rot_axis(double R[9], const double a[3], double deg)
{
    double c = cos(deg * 3.14159265358979323846 / 180), s = sin(deg * 3.14159265358979323846 / 180), C = 1 - c;
    R[0] = c + a[0] * a[0] * C; R[1] = a[0] * a[1] * C - a[2] * s; R[2] = a[0] * a[2] * C + a[1] * s;
    R[3] = a[1] * a[0] * C + a[2] * s; R[4] = c + a[1] * a[1] * C; R[5] = a[1] * a[2] * C - a[0] * s;
    R[6] = a[2] * a[0] * C - a[1] * s; R[7] = a[2] * a[1] * C + a[0] * s; R[8] = c + a[2] * a[2] * C;
}

int cli_turn_params(double *range_deg, double *position_weight)
{
    double r = env_num("SSM_TURN_RANGE", 25.0), w = env_num("SSM_TURN_POSW", 0.6);
    *range_deg = r;
    *position_weight = w > 0 ? w : -1.0;
    return r > 0 && r <= 180 ? 0 : -1;
}

/* ---------------------------------------------------------------- QC of a written mesh */
void cli_qc_mesh(const double *v, size_t nv, const uint32_t *t, size_t nt, const cli_surf *subj, cli_qc *q)
{
    gmmreg_mesh_bvh b;
    size_t i;
    double *d = (double *)malloc(sizeof(double) * (nv ? nv : 1));
    memset(q, 0, sizeof *q);
    q->valid = 0;
    memset(&b, 0, sizeof b);
    if (!d || gmmreg_mesh_bvh_build(&b, subj->v, subj->nv, subj->t, subj->nt, NULL) != GMMREG_OK) { free(d); return; }
    for (i = 0; i < nv; i++) {
        gmmreg_closest c;
        gmmreg_mesh_closest(&b, v + 3 * i, &c);
        d[i] = sqrt(c.dist2);
        q->mean_mm += d[i] / (double)nv;
        if (d[i] > q->max_mm) q->max_mm = d[i];
    }
    {   /* 95th percentile by counting (no sort): bisection on the value */
        double lo = 0, hi = q->max_mm;
        int it;
        for (it = 0; it < 40; it++) {
            double mid = 0.5 * (lo + hi);
            size_t cnt = 0;
            for (i = 0; i < nv; i++) cnt += d[i] <= mid;
            if ((double)cnt >= 0.95 * (double)nv) hi = mid; else lo = mid;
        }
        q->p95_mm = hi;
    }
    for (i = 0; i < nt; i++) {   /* faces whose normal opposes the subject's at their centre */
        const double *A = v + 3 * t[3 * i], *B = v + 3 * t[3 * i + 1], *C = v + 3 * t[3 * i + 2];
        double u[3], w[3], n[3], c3[3], l;
        gmmreg_closest c;
        int r;
        for (r = 0; r < 3; r++) { u[r] = B[r] - A[r]; w[r] = C[r] - A[r]; c3[r] = (A[r] + B[r] + C[r]) / 3; }
        n[0] = u[1] * w[2] - u[2] * w[1]; n[1] = u[2] * w[0] - u[0] * w[2]; n[2] = u[0] * w[1] - u[1] * w[0];
        l = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        if (!(l > 1e-12)) { q->degenerate++; continue; }
        gmmreg_mesh_closest(&b, c3, &c);
        {
            const double *P = subj->v + 3 * subj->t[3 * c.tri], *Q = subj->v + 3 * subj->t[3 * c.tri + 1], *R = subj->v + 3 * subj->t[3 * c.tri + 2];
            double a2[3], b2[3], m[3];
            for (r = 0; r < 3; r++) { a2[r] = Q[r] - P[r]; b2[r] = R[r] - P[r]; }
            m[0] = a2[1] * b2[2] - a2[2] * b2[1]; m[1] = a2[2] * b2[0] - a2[0] * b2[2]; m[2] = a2[0] * b2[1] - a2[1] * b2[0];
            if (n[0] * m[0] + n[1] * m[1] + n[2] * m[2] < 0) q->flipped++;
        }
    }
    q->faces = nt;
    q->valid = 1;
    gmmreg_mesh_bvh_free(&b);
    free(d);
}

/* Flags (thresholds documented in docs/cli.md, "qc.json"); returns their count. */
int cli_qc_flags(const cli_qc *q, double folded_fraction, double groom_removed, long genus, size_t components, double turn_deg,
                 char *buf, size_t n)
{
    int f = 0;
    size_t k = 0;
#define CLI__FLAG(...) do { int w_ = snprintf(buf + k, k < n ? n - k : 0, "%s", f ? "; " : ""); if (w_ > 0) k += (size_t)w_; \
                            w_ = snprintf(buf + k, k < n ? n - k : 0, __VA_ARGS__); if (w_ > 0) k += (size_t)w_; if (k > n) k = n; f++; } while (0)
    if (n) buf[0] = 0;
    if (!q->valid) CLI__FLAG("no QC of the written mesh (its subject surface could not be read)");
    else {
        if (q->mean_mm > CLI_QC_MEAN_MM) CLI__FLAG("mean distance %.2f mm > %.2f", q->mean_mm, CLI_QC_MEAN_MM);
        if (q->max_mm > CLI_QC_MAX_MM) CLI__FLAG("max distance %.2f mm > %.1f", q->max_mm, CLI_QC_MAX_MM);
        if ((double)q->flipped > CLI_QC_FLIPPED * (double)q->faces) CLI__FLAG("%lu flipped faces (%.2f%% > %.1f%%)", (unsigned long)q->flipped, 100.0 * (double)q->flipped / (double)(q->faces ? q->faces : 1), 100 * CLI_QC_FLIPPED);
        if (q->degenerate) CLI__FLAG("%lu degenerate faces", (unsigned long)q->degenerate);
        if (folded_fraction > CLI_QC_FOLDED) CLI__FLAG("%.1f%% folded vertices (> %.0f%%)", 100 * folded_fraction, 100 * CLI_QC_FOLDED);
    }
    if (genus > 0) CLI__FLAG("subject surface genus %ld", genus);
    if (components > 1) CLI__FLAG("subject surface in %lu pieces", (unsigned long)components);
    if (groom_removed > CLI_QC_GROOM_REMOVED) CLI__FLAG("grooming removed %.1f%% of the foreground (> %.0f%%)", 100 * groom_removed, 100 * CLI_QC_GROOM_REMOVED);
    if (turn_deg > CLI_QC_TURN_DEG) CLI__FLAG("placement turned the template %.0f deg (> %.0f)", turn_deg, CLI_QC_TURN_DEG);
#undef CLI__FLAG
    return f;
}

/* ---------------------------------------------------------------- robust 9-parameter refinement */
/* Solve the n x n SPD system A x = b (A destroyed) by Cholesky; -1 when not positive definite. */
static int chol_solve(double *A, double *b, int n)
{
    int i, j, k;
    for (j = 0; j < n; j++) {
        double d = A[n * j + j];
        for (k = 0; k < j; k++) d -= A[n * j + k] * A[n * j + k];
        if (!(d > 0)) return -1;
        d = sqrt(d);
        A[n * j + j] = d;
        for (i = j + 1; i < n; i++) {
            double s = A[n * i + j];
            for (k = 0; k < j; k++) s -= A[n * i + k] * A[n * j + k];
            A[n * i + j] = s / d;
        }
    }
    for (i = 0; i < n; i++) { double s = b[i]; for (k = 0; k < i; k++) s -= A[n * i + k] * b[k]; b[i] = s / A[n * i + i]; }
    for (i = n - 1; i >= 0; i--) { double s = b[i]; for (k = i + 1; k < n; k++) s -= A[n * k + i] * b[k]; b[i] = s / A[n * i + i]; }
    return 0;
}

int cli_place_robust(double T[16], const double *mv, const double *mw, size_t m, const double *fv, size_t fn,
                     const uint32_t *ft, size_t fnt, double *turn_deg, double *sigma)
{
    const double pi = 3.14159265358979323846;
    const int iters = (int)env_num("SSM_ROBUST_ITERS", 40);
    const double tukey_c = env_num("SSM_ROBUST_C", 4.685), sig_floor = env_num("SSM_ROBUST_FLOOR", 0.3);
    gmmreg_mesh_bvh b;
    size_t *idx = (size_t *)malloc(sizeof(size_t) * (m + 1)), ns, i;
    double *x = NULL, *r = NULL, *ar = NULL, *J = NULL, *pw = NULL;
    double c[3] = {0, 0, 0}, C[9] = {0}, ev[3], V[9], AtA[9], w2[3], P[9], Pi[9], U[9], U0[9], s[3], d[3], sig = 0;
    int it, k, q, j, rc = -1;
    if (!idx) return -1;
    ns = cli_grid_subsample(mv, m, 2000, idx);
    x = (double *)malloc(sizeof(double) * 3 * (ns + 1));
    r = (double *)malloc(sizeof(double) * (ns + 1));
    ar = (double *)malloc(sizeof(double) * (ns + 1));
    J = (double *)malloc(sizeof(double) * 9 * (ns + 1));
    pw = (double *)malloc(sizeof(double) * (ns + 1));
    memset(&b, 0, sizeof b);
    if (ns < 12 || !x || !r || !ar || !J || !pw) goto out;
    for (i = 0; i < ns; i++) { memcpy(x + 3 * i, mv + 3 * idx[i], 3 * sizeof(double)); pw[i] = mw ? mw[idx[i]] : 1.0; }
    if (gmmreg_mesh_bvh_build(&b, fv, fn, ft, fnt, NULL) != GMMREG_OK) goto out;
    /* principal axes V of the moving sample about its centroid c */
    for (i = 0; i < ns; i++) for (k = 0; k < 3; k++) c[k] += x[3 * i + k] / (double)ns;
    for (i = 0; i < ns; i++) for (k = 0; k < 3; k++) for (q = 0; q < 3; q++) C[3 * k + q] += (x[3 * i + k] - c[k]) * (x[3 * i + q] - c[q]);
    cli_jacobi(C, 3, ev, V);
    /* T's linear part A = U P (polar); the sizes s_k = v_k' P v_k along those axes; d = T(c) */
    for (k = 0; k < 3; k++) for (q = 0; q < 3; q++) { double a = 0; for (j = 0; j < 3; j++) a += T[4 * j + k] * T[4 * j + q]; AtA[3 * k + q] = a; }
    {
        double Vp[9];
        cli_jacobi(AtA, 3, w2, Vp);
        for (k = 0; k < 3; k++) if (!(w2[k] > 0)) goto out;
        for (k = 0; k < 3; k++) for (q = 0; q < 3; q++) {
            double a = 0, ai = 0;
            for (j = 0; j < 3; j++) { a += Vp[3 * k + j] * sqrt(w2[j]) * Vp[3 * q + j]; ai += Vp[3 * k + j] / sqrt(w2[j]) * Vp[3 * q + j]; }
            P[3 * k + q] = a; Pi[3 * k + q] = ai;
        }
    }
    for (k = 0; k < 3; k++) for (q = 0; q < 3; q++) { double a = 0; for (j = 0; j < 3; j++) a += T[4 * k + j] * Pi[3 * j + q]; U[3 * k + q] = a; }
    for (k = 0; k < 3; k++) { double a = 0; for (j = 0; j < 3; j++) for (q = 0; q < 3; q++) a += V[3 * j + k] * P[3 * j + q] * V[3 * q + k]; s[k] = a; }
    for (k = 0; k < 3; k++) d[k] = T[4 * k] * c[0] + T[4 * k + 1] * c[1] + T[4 * k + 2] * c[2] + T[4 * k + 3];
    memcpy(U0, U, sizeof U);
    for (it = 0; it < iters; it++) {
        double H[81] = {0}, g[9] = {0}, med, step2 = 0;
        /* residuals and Jacobian rows at the current pose */
        for (i = 0; i < ns; i++) {
            double e[3], z[3], wv[3], y[3], nrm[3], pl[3], l;
            gmmreg_closest cl;
            const uint32_t *t3;
            const double *p0, *p1, *p2;
            for (k = 0; k < 3; k++) { e[k] = 0; for (j = 0; j < 3; j++) e[k] += V[3 * j + k] * (x[3 * i + j] - c[j]); }   /* V' (x - c) */
            for (k = 0; k < 3; k++) { z[k] = 0; for (j = 0; j < 3; j++) z[k] += V[3 * k + j] * s[j] * e[j]; }               /* S (x - c) */
            for (k = 0; k < 3; k++) { wv[k] = U[3 * k] * z[0] + U[3 * k + 1] * z[1] + U[3 * k + 2] * z[2]; y[k] = wv[k] + d[k]; }
            gmmreg_mesh_closest(&b, y, &cl);
            t3 = ft + 3 * cl.tri; p0 = fv + 3 * t3[0]; p1 = fv + 3 * t3[1]; p2 = fv + 3 * t3[2];
            {
                double u1[3], u2[3];
                for (k = 0; k < 3; k++) { u1[k] = p1[k] - p0[k]; u2[k] = p2[k] - p0[k]; }
                nrm[0] = u1[1] * u2[2] - u1[2] * u2[1]; nrm[1] = u1[2] * u2[0] - u1[0] * u2[2]; nrm[2] = u1[0] * u2[1] - u1[1] * u2[0];
                l = sqrt(nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]);
            }
            if (!(l > 0)) { r[i] = 0; for (k = 0; k < 9; k++) J[9 * i + k] = 0; ar[i] = 0; continue; }
            for (k = 0; k < 3; k++) { nrm[k] /= l; pl[k] = cl.point[k]; }
            r[i] = nrm[0] * (y[0] - pl[0]) + nrm[1] * (y[1] - pl[1]) + nrm[2] * (y[2] - pl[2]);
            ar[i] = fabs(r[i]);
            /* d r / d theta = w x n; d r / d s_k = n . U v_k (v_k . (x - c)); d r / d d = n */
            J[9 * i] = wv[1] * nrm[2] - wv[2] * nrm[1]; J[9 * i + 1] = wv[2] * nrm[0] - wv[0] * nrm[2]; J[9 * i + 2] = wv[0] * nrm[1] - wv[1] * nrm[0];
            for (k = 0; k < 3; k++) {
                double uv[3];
                for (q = 0; q < 3; q++) uv[q] = U[3 * q] * V[k] + U[3 * q + 1] * V[3 + k] + U[3 * q + 2] * V[6 + k];
                J[9 * i + 3 + k] = (nrm[0] * uv[0] + nrm[1] * uv[1] + nrm[2] * uv[2]) * e[k];
            }
            for (k = 0; k < 3; k++) J[9 * i + 6 + k] = nrm[k];
        }
        med = cli_median_sort(ar, ns);
        sig = 1.4826 * med;
        if (sig < sig_floor) sig = sig_floor;
        for (i = 0; i < ns; i++) {
            double u = r[i] / (tukey_c * sig), wgt = fabs(u) < 1 ? pw[i] * (1 - u * u) * (1 - u * u) : 0;
            if (wgt == 0) continue;
            for (k = 0; k < 9; k++) { g[k] -= wgt * J[9 * i + k] * r[i]; for (q = 0; q < 9; q++) H[9 * k + q] += wgt * J[9 * i + k] * J[9 * i + q]; }
        }
        for (k = 0; k < 9; k++) H[10 * k] *= 1.0 + 1e-6;
        if (chol_solve(H, g, 9)) goto out;
        /* update: U <- exp(dtheta) U, s += ds, d += dd */
        {
            double th = sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
            if (th > 1e-12) {
                double ax[3] = {g[0] / th, g[1] / th, g[2] / th}, R[9], N[9];
                rot_axis(R, ax, th * 180.0 / pi);
                for (k = 0; k < 3; k++) for (q = 0; q < 3; q++) N[3 * k + q] = R[3 * k] * U[q] + R[3 * k + 1] * U[3 + q] + R[3 * k + 2] * U[6 + q];
                memcpy(U, N, sizeof N);
            }
            for (k = 0; k < 3; k++) { s[k] += g[3 + k]; d[k] += g[6 + k]; if (!(s[k] > 0)) goto out; }
            for (k = 0; k < 9; k++) step2 += g[k] * g[k];
        }
        if (step2 < 1e-12) break;
    }
    /* T = [U S | d - U S c] */
    {
        double US[9];
        for (k = 0; k < 3; k++) for (q = 0; q < 3; q++) {
            double a = 0;
            for (j = 0; j < 3; j++) a += U[3 * k + j] * (V[3 * j] * s[0] * V[3 * q] + V[3 * j + 1] * s[1] * V[3 * q + 1] + V[3 * j + 2] * s[2] * V[3 * q + 2]);
            US[3 * k + q] = a;
        }
        for (k = 0; k < 3; k++) {
            for (q = 0; q < 3; q++) T[4 * k + q] = US[3 * k + q];
            T[4 * k + 3] = d[k] - (US[3 * k] * c[0] + US[3 * k + 1] * c[1] + US[3 * k + 2] * c[2]);
        }
        T[12] = T[13] = T[14] = 0; T[15] = 1;
    }
    if (turn_deg) {
        double tr = 0;
        for (k = 0; k < 3; k++) for (q = 0; q < 3; q++) tr += U[3 * k + q] * U0[3 * k + q];
        tr = 0.5 * (tr - 1.0);
        *turn_deg = acos(tr > 1 ? 1 : tr < -1 ? -1 : tr) * 180.0 / pi;
    }
    if (sigma) *sigma = sig;
    rc = 0;
out:
    gmmreg_mesh_bvh_free(&b);
    free(idx); free(x); free(r); free(ar); free(J); free(pw);
    return rc;
}

/* ---------------------------------------------------------------- left / right (mirror) */
/* Fit of a placement T: the mean of (a) the distance of each posed moving point to the fixed
   surface (triangles) and (b) the distance of each of up to 5000 grid-stratified fixed points to
   its nearest posed moving point; no sampling floor in (a), (b) sees fixed parts the moving
   points do not cover. -1 when out of memory. */
static double place_fit(const double T[16], const double *mv, size_t m, const double *fx, size_t n, const uint32_t *ft, size_t nt)
{
    size_t nb = 0, i;
    double *a = (double *)malloc(sizeof(double) * 3 * (m ? m : 1)), *b = cli_grid_subset_points(fx, n, 5000, &nb), s0 = 0, s1 = 0;
    gmmreg_kdtree ta;
    gmmreg_mesh_bvh bvh;
    int okA = 0, okB = 0;
    memset(&ta, 0, sizeof ta); memset(&bvh, 0, sizeof bvh);
    if (a && b) {
        cli_apply_affine(a, mv, m, T);
        okA = gmmreg_kdtree_build(&ta, a, m, 3, NULL) == GMMREG_OK;
        okB = okA && gmmreg_mesh_bvh_build(&bvh, fx, n, ft, nt, NULL) == GMMREG_OK;
    }
    if (okB) {
        for (i = 0; i < m; i++) { gmmreg_closest c; gmmreg_mesh_closest(&bvh, a + 3 * i, &c); s0 += sqrt(c.dist2); }
        for (i = 0; i < nb; i++) { double d2 = 0; gmmreg_kdtree_nearest(&ta, b + 3 * i, &d2); s1 += sqrt(d2); }
        s0 /= (double)m; s1 /= (double)nb;
    }
    if (okA) gmmreg_kdtree_free(&ta);
    if (okB) gmmreg_mesh_bvh_free(&bvh);
    free(a); free(b);
    return okB ? 0.5 * (s0 + s1) : -1;
}

/* Placement onto the surface points fx and onto their mirror image across the plane x = cx
   (x -> 2 cx - x in the frame of fx; triangles ft), the better fit kept (lower place_fit): a population that mixes left and right organs (adrenal glands,
   kidneys, femurs of both sides) cannot be put in correspondence by proper rotations alone.
   Returns 1 when the mirror image won (res is its placement, onto the mirrored points), 0 when
   the surface as given won, -1 after a message in err. */
int cli_place_reflect(cli_place_result *res, const double *mv, size_t m, const double *fx, size_t n, const uint32_t *ft, size_t nt,
                      double cx, int mode, double chamfer[2], char *err, size_t en)
{
    cli_place_result rm;
    double *mx;
    size_t i;
    if (mode == CLI_PLACE_SIMILARITY) { snprintf(err, en, "--reflect auto needs a multi-start placement (not --placement similarity)"); return -1; }
    if (cli_place(res, mv, m, fx, n, mode, err, en)) return -1;
    if (!(mx = (double *)malloc(sizeof(double) * 3 * (n ? n : 1)))) { snprintf(err, en, "out of memory"); return -1; }
    for (i = 0; i < n; i++) { mx[3 * i] = 2.0 * cx - fx[3 * i]; mx[3 * i + 1] = fx[3 * i + 1]; mx[3 * i + 2] = fx[3 * i + 2]; }
    chamfer[0] = place_fit(res->T, mv, m, fx, n, ft, nt);
    if (cli_place(&rm, mv, m, mx, n, mode, err, en)) { free(mx); return -1; }
    chamfer[1] = place_fit(rm.T, mv, m, mx, n, ft, nt);   /* the mirror's triangles reversed: distances alike */
    free(mx);
    if (chamfer[0] < 0 || chamfer[1] < 0) { snprintf(err, en, "out of memory"); return -1; }
    if (!(chamfer[1] < chamfer[0])) return 0;
    *res = rm;
    return 1;
}

void cli_mirror_x(double *v, size_t nv, uint32_t *t, size_t nt, double cx)
{
    size_t i;
    for (i = 0; i < nv; i++) v[3 * i] = 2.0 * cx - v[3 * i];
    for (i = 0; t && i < nt; i++) { uint32_t s = t[3 * i + 1]; t[3 * i + 1] = t[3 * i + 2]; t[3 * i + 2] = s; }
}
