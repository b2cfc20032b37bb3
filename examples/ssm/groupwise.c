/* Groupwise correspondence glue of the ssm tool: the entropy step itself (ShapeWorks' cost,
   Cates et al. 2007, in the K x K dual) and the Procrustes mean are gmm_reg.h's
   gmmreg_groupwise and gmmreg_procrustes_mean; here the subjects' surfaces become BVHs, the
   tuning hooks are read from the environment, and the tool's small helpers (Jacobi, vertex
   adjacency) live. */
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

/* The entropy step (gmmreg_groupwise) on the subjects' surfaces: one BVH per used subject. */
int cli_groupwise(double *X, size_t K, size_t N, const int *ok, const cli_surf *surf, const uint32_t *adj_start,
                  const uint32_t *adj, const cli_gw_opts *o, cli_gw_info *info, char *err, size_t en)
{
    size_t k, Kk = 0;
    gmmreg_mesh_bvh *bvh;
    gmmreg_groupwise_params gp;
    gmmreg_groupwise_info gi;
    gmmreg_result r = GMMREG_OK;
    memset(info, 0, sizeof *info);
    memset(&gi, 0, sizeof gi);
    for (k = 0; k < K; k++) Kk += ok[k] != 0;
    if (Kk < 3) { snprintf(err, en, "groupwise needs at least 3 corresponded subjects (%lu)", (unsigned long)Kk); return -1; }
    if (!(bvh = (gmmreg_mesh_bvh *)calloc(K, sizeof *bvh))) { snprintf(err, en, "out of memory"); return -1; }
    for (k = 0; k < K && r == GMMREG_OK; k++)
        if (ok[k]) r = gmmreg_mesh_bvh_build(&bvh[k], surf[k].v, surf[k].nv, surf[k].t, surf[k].nt, NULL);
    memset(&gp, 0, sizeof gp);
    gp.iterations = o->iterations;
    gp.alpha0 = o->alpha0; gp.alpha1 = o->alpha1; gp.step = o->step;
    gp.smooth = o->smooth > 0 ? o->smooth : -1;
    gp.max_step = o->max_step_mm; gp.rigid_deg = o->rigid_deg > 0 ? o->rigid_deg : 0;
    if (r == GMMREG_OK && o->iterations > 0) r = gmmreg_groupwise(X, K, N, ok, bvh, adj_start, adj, &gp, &gi, NULL);
    for (k = 0; k < K; k++) gmmreg_mesh_bvh_free(&bvh[k]);
    free(bvh);
    if (r != GMMREG_OK) { snprintf(err, en, "%s", gmmreg_result_string(r)); return -1; }
    if (o->iterations > 0) {
        info->iterations = gi.iterations; info->entropy_start = gi.entropy_start; info->entropy_end = gi.entropy_end;
        info->rms_move_mm = gi.rms_move;
    }
    return 0;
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
