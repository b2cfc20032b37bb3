/* Groupwise correspondence step shared by the correspondence methods of the ssm tool:
   after the pairwise stage, every subject's points slide on their own surface to lower the
   population's shape entropy (ShapeWorks' cost, Cates et al. 2007: H = 1/2 log det(Sigma +
   alpha I), Sigma the covariance of the similarity-aligned shapes). In the K x K dual, the
   descent step of H with step alpha moves aligned shape k by
       d_k = -sum_i alpha / (lambda_i + alpha) b_ik u_i,
   i.e. each principal component i of the shape is shrunk by lambda_i / (lambda_i + alpha): the
   population's weak directions (what the few strong modes do not explain) are removed first.
   Each step goes back to the subject's frame, is projected onto the tangent plane of its
   surface, smoothed over the template's connectivity (so points move together and stay spread:
   a smooth field cannot collapse them) and capped, and each point is snapped back to the
   closest point of its surface. */
#define _POSIX_C_SOURCE 200809L
#include "cli.h"
#include "gmm_reg.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Symmetric eigen-decomposition by cyclic Jacobi (n small): a destroyed, w eigenvalues, v columns. */
void cli_jacobi(double *a, size_t n, double *w, double *v)
{
    size_t i, j, k;
    int sweep;
    for (i = 0; i < n; i++) for (j = 0; j < n; j++) v[i * n + j] = i == j;
    for (sweep = 0; sweep < 100; sweep++) {
        double off = 0, tot = 0;
        for (i = 0; i < n; i++) for (j = 0; j < n; j++) { tot += a[i * n + j] * a[i * n + j]; if (i != j) off += a[i * n + j] * a[i * n + j]; }
        if (off <= 1e-28 * tot || off == 0) break;
        for (i = 0; i + 1 < n; i++) for (j = i + 1; j < n; j++) {
            double aij = a[i * n + j], th, t, c, s;
            if (fabs(aij) < 1e-300) continue;
            th = (a[j * n + j] - a[i * n + i]) / (2 * aij);
            t = (th >= 0 ? 1.0 : -1.0) / (fabs(th) + sqrt(th * th + 1));
            c = 1 / sqrt(t * t + 1); s = t * c;
            for (k = 0; k < n; k++) { double x = a[k * n + i], y = a[k * n + j]; a[k * n + i] = c * x - s * y; a[k * n + j] = s * x + c * y; }
            for (k = 0; k < n; k++) { double x = a[i * n + k], y = a[j * n + k]; a[i * n + k] = c * x - s * y; a[j * n + k] = s * x + c * y; }
            for (k = 0; k < n; k++) { double x = v[k * n + i], y = v[k * n + j]; v[k * n + i] = c * x - s * y; v[k * n + j] = s * x + c * y; }
        }
    }
    for (i = 0; i < n; i++) w[i] = a[i * n + i];
}

/* Similarity (s R, t) taking points p onto q (n points) in the least-squares sense (Horn 1987,
   unit quaternion from the 4x4 matrix of the cross-covariance). M = s R row-major, y = M x + t. */
static void gw_similarity(const double *p, const double *q, size_t n, double M[9], double t[3], double *scale)
{
    double cp[3] = {0, 0, 0}, cq[3] = {0, 0, 0}, S[9] = {0}, N[16], V[16], w[4], sp = 0, sq = 0, R[9], a, b, c, d;
    size_t i;
    int r, k, best = 0;
    for (i = 0; i < n; i++) for (k = 0; k < 3; k++) { cp[k] += p[3 * i + k]; cq[k] += q[3 * i + k]; }
    for (k = 0; k < 3; k++) { cp[k] /= (double)n; cq[k] /= (double)n; }
    for (i = 0; i < n; i++)
        for (r = 0; r < 3; r++) {
            double x = p[3 * i + r] - cp[r];
            sp += x * x; sq += (q[3 * i + r] - cq[r]) * (q[3 * i + r] - cq[r]);
            for (k = 0; k < 3; k++) S[3 * r + k] += x * (q[3 * i + k] - cq[k]);
        }
    N[0] = S[0] + S[4] + S[8]; N[5] = S[0] - S[4] - S[8]; N[10] = -S[0] + S[4] - S[8]; N[15] = -S[0] - S[4] + S[8];
    N[1] = N[4] = S[5] - S[7]; N[2] = N[8] = S[6] - S[2]; N[3] = N[12] = S[1] - S[3];
    N[6] = N[9] = S[1] + S[3]; N[7] = N[13] = S[6] + S[2]; N[11] = N[14] = S[5] + S[7];
    cli_jacobi(N, 4, w, V);
    for (k = 1; k < 4; k++) if (w[k] > w[best]) best = k;
    a = V[best]; b = V[4 + best]; c = V[8 + best]; d = V[12 + best];
    R[0] = a * a + b * b - c * c - d * d; R[1] = 2 * (b * c - a * d); R[2] = 2 * (b * d + a * c);
    R[3] = 2 * (b * c + a * d); R[4] = a * a - b * b + c * c - d * d; R[5] = 2 * (c * d - a * b);
    R[6] = 2 * (b * d - a * c); R[7] = 2 * (c * d + a * b); R[8] = a * a - b * b - c * c + d * d;
    *scale = sp > 0 ? sqrt(sq / sp) : 1.0;   /* symmetric scale: sizes of both sets */
    for (r = 0; r < 3; r++) {
        t[r] = cq[r];
        for (k = 0; k < 3; k++) { M[3 * r + k] = *scale * R[3 * r + k]; t[r] -= M[3 * r + k] * cp[k]; }
    }
}

/* What the steps of one cli_groupwise iteration share: the Kk corresponded subjects (map into
   the K inputs), their points X (N each), the aligned copies Y with their mean, each one's
   similarity (M = s R, T, sc), the K x K Gram matrix G with its eigenvectors V and values w,
   the entropy weights W, the step D, a scratch vector and each subject's surface BVH. */
typedef struct gw_state {
    double *X;
    size_t N, Kk, *map;
    const cli_surf *surf;
    const uint32_t *adj_start, *adj;
    double *Y, *mean, *M, *T, *sc, *G, *V, *w, *W, *D, *tmp;
    gmmreg_mesh_bvh *bvh;
} gw_state;

/* Step 1: similarity GPA (mean initialised with the first shape, three rounds); Y centred. */
static void gw_align(gw_state *GW)
{
    size_t i, j, r;
    int g;
    /* similarity GPA: mean initialised with the first shape, three rounds */
    memcpy(GW->mean, GW->X + 3 * GW->N * GW->map[0], sizeof(double) * 3 * GW->N);
    for (g = 0; g < 3; g++) {
        memset(GW->tmp, 0, sizeof(double) * 3 * GW->N);
        for (j = 0; j < GW->Kk; j++) {
            const double *x = GW->X + 3 * GW->N * GW->map[j];
            double *y = GW->Y + 3 * GW->N * j;
            gw_similarity(x, GW->mean, GW->N, GW->M + 9 * j, GW->T + 3 * j, &GW->sc[j]);
            for (i = 0; i < GW->N; i++) for (r = 0; r < 3; r++) {
                y[3 * i + r] = GW->M[9 * j + 3 * r] * x[3 * i] + GW->M[9 * j + 3 * r + 1] * x[3 * i + 1] + GW->M[9 * j + 3 * r + 2] * x[3 * i + 2] + GW->T[3 * j + r];
                GW->tmp[3 * i + r] += y[3 * i + r] / (double)GW->Kk;
            }
        }
        memcpy(GW->mean, GW->tmp, sizeof(double) * 3 * GW->N);
    }
    for (j = 0; j < GW->Kk; j++) for (i = 0; i < 3 * GW->N; i++) GW->Y[3 * GW->N * j + i] -= GW->mean[i];
}

/* Step 2: dual PCA of Y, the entropy (log det of the regularised covariance) and its descent
   step D = -step W Y. Returns the entropy. */
static double gw_entropy_step(gw_state *GW, const cli_gw_opts *o, size_t it)
{
    size_t i, j, k;
    double lsum = 0, alpha, ent = 0;
    /* dual PCA: G = Y Y^T, lambda = eig / (K - 1) */
    for (j = 0; j < GW->Kk; j++) for (k = j; k < GW->Kk; k++) {
        double s = 0;
        const double *a = GW->Y + 3 * GW->N * j, *b = GW->Y + 3 * GW->N * k;
        for (i = 0; i < 3 * GW->N; i++) s += a[i] * b[i];
        GW->G[j * GW->Kk + k] = GW->G[k * GW->Kk + j] = s;
    }
    cli_jacobi(GW->G, GW->Kk, GW->w, GW->V);
    for (j = 0; j < GW->Kk; j++) { GW->w[j] = GW->w[j] > 0 ? GW->w[j] / (double)(GW->Kk - 1) : 0; lsum += GW->w[j]; }
    /* alpha: a fraction of the mean variance per mode, annealed from o->alpha0 to o->alpha1 */
    {
        double f = o->iterations > 1 ? (double)it / (double)(o->iterations - 1) : 1.0;
        alpha = lsum / (double)(GW->Kk - 1) * o->alpha0 * pow(o->alpha1 / o->alpha0, f);
    }
    for (j = 0; j < GW->Kk; j++) ent += 0.5 * log(GW->w[j] + alpha);
    /* W = V diag(alpha / (lambda + alpha)) V^T; D = -W Y */
    for (j = 0; j < GW->Kk; j++) for (k = 0; k < GW->Kk; k++) {
        double s = 0;
        size_t m;
        for (m = 0; m < GW->Kk; m++) s += GW->V[j * GW->Kk + m] * GW->V[k * GW->Kk + m] * alpha / (GW->w[m] + alpha);
        GW->W[j * GW->Kk + k] = s;
    }
    for (j = 0; j < GW->Kk; j++) {
        double *d = GW->D + 3 * GW->N * j;
        memset(d, 0, sizeof(double) * 3 * GW->N);
        for (k = 0; k < GW->Kk; k++) {
            double c = -o->step * GW->W[j * GW->Kk + k];
            const double *y = GW->Y + 3 * GW->N * k;
            if (c == 0) continue;
            for (i = 0; i < 3 * GW->N; i++) d[i] += c * y[i];
        }
    }
    return ent;
}

/* The rotation-only form of a step field d on points x (n): the small rotation w (about the
   points' centroid c) whose field w x (x_i - c) fits d in the least-squares sense,
   (sum [r_i]x^T [r_i]x) w = sum r_i x d_i, capped at max_deg; d is replaced by that field. */
static void gw_rigid_field(const double *x, double *d, size_t n, double max_deg)
{
    double c[3] = {0, 0, 0}, A[9] = {0}, b[3] = {0, 0, 0}, w[3], det, l, cap = max_deg * 3.14159265358979323846 / 180;
    size_t i;
    int r;
    if (!n) return;
    for (i = 0; i < n; i++) for (r = 0; r < 3; r++) c[r] += x[3 * i + r] / (double)n;
    for (i = 0; i < n; i++) {
        double q[3], rr;
        for (r = 0; r < 3; r++) q[r] = x[3 * i + r] - c[r];
        rr = q[0] * q[0] + q[1] * q[1] + q[2] * q[2];
        /* [q]x^T [q]x = |q|^2 I - q q^T */
        A[0] += rr - q[0] * q[0]; A[4] += rr - q[1] * q[1]; A[8] += rr - q[2] * q[2];
        A[1] -= q[0] * q[1]; A[2] -= q[0] * q[2]; A[5] -= q[1] * q[2];
        b[0] += q[1] * d[3 * i + 2] - q[2] * d[3 * i + 1];
        b[1] += q[2] * d[3 * i] - q[0] * d[3 * i + 2];
        b[2] += q[0] * d[3 * i + 1] - q[1] * d[3 * i];
    }
    A[3] = A[1]; A[6] = A[2]; A[7] = A[5];
    det = A[0] * (A[4] * A[8] - A[5] * A[7]) - A[1] * (A[3] * A[8] - A[5] * A[6]) + A[2] * (A[3] * A[7] - A[4] * A[6]);
    if (!(fabs(det) > 0)) { memset(d, 0, sizeof(double) * 3 * n); return; }
    w[0] = (b[0] * (A[4] * A[8] - A[5] * A[7]) - A[1] * (b[1] * A[8] - A[5] * b[2]) + A[2] * (b[1] * A[7] - A[4] * b[2])) / det;
    w[1] = (A[0] * (b[1] * A[8] - A[5] * b[2]) - b[0] * (A[3] * A[8] - A[5] * A[6]) + A[2] * (A[3] * b[2] - b[1] * A[6])) / det;
    w[2] = (A[0] * (A[4] * b[2] - b[1] * A[7]) - A[1] * (A[3] * b[2] - b[1] * A[6]) + b[0] * (A[3] * A[7] - A[4] * A[6])) / det;
    l = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
    if (l > cap) for (r = 0; r < 3; r++) w[r] *= cap / l;
    for (i = 0; i < n; i++) {
        double q[3];
        for (r = 0; r < 3; r++) q[r] = x[3 * i + r] - c[r];
        d[3 * i] = w[1] * q[2] - w[2] * q[1];
        d[3 * i + 1] = w[2] * q[0] - w[0] * q[2];
        d[3 * i + 2] = w[0] * q[1] - w[1] * q[0];
    }
}

/* Step 3: the step back in each subject's frame, made tangential, smoothed over the template's
   adjacency, capped and snapped onto the subject's surface. Returns the summed squared move. */
static double gw_move(gw_state *GW, const cli_gw_opts *o)
{
    size_t i, j, r;
    double moved = 0;
    /* back to each subject's frame, tangential, smoothed, capped, snapped to its surface */
    for (j = 0; j < GW->Kk; j++) {
        double *x = GW->X + 3 * GW->N * GW->map[j], *d = GW->D + 3 * GW->N * j, *Mj = GW->M + 9 * j, s2 = GW->sc[j] * GW->sc[j];
        int sm;
        for (i = 0; i < GW->N; i++) {
            double e[3], nrm[3], dn, l;
            gmmreg_closest c;
            const double *A, *B, *C;
            const cli_surf *S = &GW->surf[GW->map[j]];
            /* M = s R: M^-1 = M^T / s^2 */
            for (r = 0; r < 3; r++) e[r] = (Mj[r] * d[3 * i] + Mj[3 + r] * d[3 * i + 1] + Mj[6 + r] * d[3 * i + 2]) / s2;
            gmmreg_mesh_closest(&GW->bvh[j], x + 3 * i, &c);
            A = S->v + 3 * S->t[3 * c.tri]; B = S->v + 3 * S->t[3 * c.tri + 1]; C = S->v + 3 * S->t[3 * c.tri + 2];
            {
                double u[3], v2[3];
                for (r = 0; r < 3; r++) { u[r] = B[r] - A[r]; v2[r] = C[r] - A[r]; }
                nrm[0] = u[1] * v2[2] - u[2] * v2[1]; nrm[1] = u[2] * v2[0] - u[0] * v2[2]; nrm[2] = u[0] * v2[1] - u[1] * v2[0];
                l = sqrt(nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]);
                if (l > 0) for (r = 0; r < 3; r++) nrm[r] /= l;
            }
            dn = e[0] * nrm[0] + e[1] * nrm[1] + e[2] * nrm[2];
            for (r = 0; r < 3; r++) d[3 * i + r] = e[r] - dn * nrm[r];
        }
        if (o->rigid_deg > 0) gw_rigid_field(x, d, GW->N, o->rigid_deg);
        for (sm = 0; sm < (o->rigid_deg > 0 ? 0 : o->smooth); sm++) {
            for (i = 0; i < GW->N; i++) {
                double acc[3] = {d[3 * i], d[3 * i + 1], d[3 * i + 2]};
                uint32_t a0 = GW->adj_start[i], a1 = GW->adj_start[i + 1], q;
                for (q = a0; q < a1; q++) for (r = 0; r < 3; r++) acc[r] += d[3 * GW->adj[q] + r];
                for (r = 0; r < 3; r++) GW->tmp[3 * i + r] = acc[r] / (double)(1 + a1 - a0);
            }
            memcpy(d, GW->tmp, sizeof(double) * 3 * GW->N);
        }
        for (i = 0; i < GW->N; i++) {
            double l = sqrt(d[3 * i] * d[3 * i] + d[3 * i + 1] * d[3 * i + 1] + d[3 * i + 2] * d[3 * i + 2]), p[3];
            gmmreg_closest c;
            if (l > o->max_step_mm && !(o->rigid_deg > 0)) for (r = 0; r < 3; r++) d[3 * i + r] *= o->max_step_mm / l;
            for (r = 0; r < 3; r++) p[r] = x[3 * i + r] + d[3 * i + r];
            gmmreg_mesh_closest(&GW->bvh[j], p, &c);
            for (r = 0; r < 3; r++) { double nw = c.point[r]; moved += (nw - x[3 * i + r]) * (nw - x[3 * i + r]); x[3 * i + r] = nw; }
        }
    }
    return moved;
}

/* Entropy-based groupwise correspondence (Cates et al. 2007, dual form): iterations of align,
   entropy step, move (the named steps above). */
int cli_groupwise(double *X, size_t K, size_t N, const int *ok, const cli_surf *surf, const uint32_t *adj_start,
                  const uint32_t *adj, const cli_gw_opts *o, cli_gw_info *info, char *err, size_t en)
{
    size_t k, j, it, Kk = 0, *map = NULL;
    double *Y = NULL, *mean = NULL, *M = NULL, *T = NULL, *sc = NULL, *G = NULL, *V = NULL, *w = NULL, *W = NULL, *D = NULL, *tmp = NULL;
    gmmreg_mesh_bvh *bvh = NULL;
    gw_state GW;
    int rc = -1;
    memset(info, 0, sizeof *info);
    for (k = 0; k < K; k++) Kk += ok[k] != 0;
    if (Kk < 3) { snprintf(err, en, "groupwise needs at least 3 corresponded subjects (%lu)", (unsigned long)Kk); return -1; }
    map = (size_t *)malloc(sizeof(size_t) * Kk);
    Y = (double *)malloc(sizeof(double) * 3 * N * Kk);
    D = (double *)malloc(sizeof(double) * 3 * N * Kk);
    mean = (double *)malloc(sizeof(double) * 3 * N);
    tmp = (double *)malloc(sizeof(double) * 3 * N);
    M = (double *)malloc(sizeof(double) * 9 * Kk);
    T = (double *)malloc(sizeof(double) * 3 * Kk);
    sc = (double *)malloc(sizeof(double) * Kk);
    G = (double *)malloc(sizeof(double) * Kk * Kk);
    V = (double *)malloc(sizeof(double) * Kk * Kk);
    W = (double *)malloc(sizeof(double) * Kk * Kk);
    w = (double *)malloc(sizeof(double) * Kk);
    bvh = (gmmreg_mesh_bvh *)calloc(Kk, sizeof *bvh);
    if (!map || !Y || !D || !mean || !tmp || !M || !T || !sc || !G || !V || !W || !w || !bvh) { snprintf(err, en, "out of memory"); goto done; }
    for (k = 0, j = 0; k < K; k++) if (ok[k]) map[j++] = k;
    for (j = 0; j < Kk; j++)
        if (gmmreg_mesh_bvh_build(&bvh[j], surf[map[j]].v, surf[map[j]].nv, surf[map[j]].t, surf[map[j]].nt, NULL) != GMMREG_OK) {
            snprintf(err, en, "out of memory"); goto done;
        }
    GW.X = X; GW.N = N; GW.Kk = Kk; GW.map = map; GW.surf = surf; GW.adj_start = adj_start; GW.adj = adj;
    GW.Y = Y; GW.mean = mean; GW.M = M; GW.T = T; GW.sc = sc; GW.G = G; GW.V = V; GW.w = w; GW.W = W; GW.D = D;
    GW.tmp = tmp; GW.bvh = bvh;
    for (it = 0; it < (size_t)o->iterations; it++) {
        double ent, moved;
        gw_align(&GW);
        ent = gw_entropy_step(&GW, o, it);
        if (it == 0) info->entropy_start = ent;
        info->entropy_end = ent;
        moved = gw_move(&GW, o);
        info->iterations = (int)it + 1;
        info->rms_move_mm = sqrt(moved / (double)(N * Kk));
    }
    rc = 0;
done:
    if (bvh) for (j = 0; j < Kk; j++) gmmreg_mesh_bvh_free(&bvh[j]);
    free(bvh); free(map); free(Y); free(D); free(mean); free(tmp); free(M); free(T); free(sc); free(G); free(V); free(W); free(w);
    return rc;
}

int cli_adjacency_from_tris(const uint32_t *t, size_t nt, size_t nv, uint32_t **start, uint32_t **adj)
{
    size_t i, k, *cnt = (size_t *)calloc(nv + 1, sizeof(size_t));
    uint32_t *s = (uint32_t *)malloc(sizeof(uint32_t) * (nv + 1)), *a = (uint32_t *)malloc(sizeof(uint32_t) * (6 * nt + 1));
    if (!cnt || !s || !a) { free(cnt); free(s); free(a); return -1; }
    /* each triangle edge gives both directions; duplicates (an edge of two triangles) are kept
       once by a final per-vertex dedup */
    for (i = 0; i < nt; i++) for (k = 0; k < 3; k++) { cnt[t[3 * i + k]] += 2; }
    s[0] = 0;
    for (i = 0; i < nv; i++) s[i + 1] = s[i] + (uint32_t)cnt[i];
    for (i = 0; i < nv; i++) cnt[i] = s[i];
    for (i = 0; i < nt; i++) for (k = 0; k < 3; k++) {
        uint32_t p = t[3 * i + k], q1 = t[3 * i + (k + 1) % 3], q2 = t[3 * i + (k + 2) % 3];
        a[cnt[p]++] = q1; a[cnt[p]++] = q2;
    }
    {   /* dedup in place, compacting */
        uint32_t w = 0;
        for (i = 0; i < nv; i++) {
            uint32_t b = s[i], e = s[i + 1], q, z, s0 = w;
            for (q = b; q < e; q++) {
                int dup = 0;
                for (z = s0; z < w; z++) if (a[z] == a[q]) { dup = 1; break; }
                if (!dup) a[w++] = a[q];
            }
            s[i] = s0;
        }
        s[nv] = w;
    }
    free(cnt);
    *start = s; *adj = a;
    return 0;
}

static double gw_env(const char *k, double def)
{
    const char *s = getenv(k);
    return s && *s ? atof(s) : def;
}

void cli_gw_defaults(cli_gw_opts *o, int steps)
{
    o->iterations = steps;
    o->alpha0 = gw_env("SSM_GW_ALPHA0", 1.0);
    o->alpha1 = gw_env("SSM_GW_ALPHA1", 0.1);
    o->step = gw_env("SSM_GW_STEP", 0.5);
    o->smooth = (int)gw_env("SSM_GW_SMOOTH", 10);
    o->max_step_mm = gw_env("SSM_GW_MAXSTEP", 1.0);
    o->rigid_deg = gw_env("SSM_GW_RIGID", 0);
}

int cli_procrustes_mean(const double *X, size_t K, size_t N, const int *ok, size_t ref, double *mean)
{
    double *acc = (double *)malloc(sizeof(double) * 3 * N), M[9], t[3], s;
    size_t k, i, r, n = 0;
    int g;
    if (!acc) return -1;
    memcpy(mean, X + 3 * N * ref, sizeof(double) * 3 * N);
    for (g = 0; g < 4; g++) {
        memset(acc, 0, sizeof(double) * 3 * N);
        for (k = 0, n = 0; k < K; k++) {
            const double *x = X + 3 * N * k;
            if (!ok[k]) continue;
            gw_similarity(x, mean, N, M, t, &s);
            for (i = 0; i < N; i++) for (r = 0; r < 3; r++)
                acc[3 * i + r] += M[3 * r] * x[3 * i] + M[3 * r + 1] * x[3 * i + 1] + M[3 * r + 2] * x[3 * i + 2] + t[r];
            n++;
        }
        if (!n) { free(acc); return -1; }
        for (i = 0; i < 3 * N; i++) mean[i] = acc[i] / (double)n;
    }
    /* into the reference shape's frame and size */
    gw_similarity(mean, X + 3 * N * ref, N, M, t, &s);
    for (i = 0; i < N; i++) {
        double p[3];
        for (r = 0; r < 3; r++) p[r] = M[3 * r] * mean[3 * i] + M[3 * r + 1] * mean[3 * i + 1] + M[3 * r + 2] * mean[3 * i + 2] + t[r];
        memcpy(mean + 3 * i, p, sizeof p);
    }
    free(acc);
    return 0;
}

int cli_procrustes_point_var(const double *X, size_t K, size_t N, const int *ok, const double *mean, double *var)
{
    double M[9], t[3], sc;
    size_t k, i, n = 0;
    int r;
    memset(var, 0, sizeof(double) * N);
    for (k = 0; k < K; k++) {
        const double *x = X + 3 * N * k;
        if (!ok[k]) continue;
        gw_similarity(x, mean, N, M, t, &sc);
        for (i = 0; i < N; i++) for (r = 0; r < 3; r++) {
            double y = M[3 * r] * x[3 * i] + M[3 * r + 1] * x[3 * i + 1] + M[3 * r + 2] * x[3 * i + 2] + t[r] - mean[3 * i + r];
            var[i] += y * y;
        }
        n++;
    }
    if (n < 2) return -1;
    for (i = 0; i < N; i++) var[i] /= (double)n;
    return 0;
}
