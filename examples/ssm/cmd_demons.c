/* ssm correspond --method demons|uniform: the prototype seed (issue 13). A reference surface is
   simplified by QEM to the landmark count with key landmarks locked (demons), or sampled
   uniformly (uniform, the seed's baseline); every surface is mapped conformally to the sphere and
   the spheres are aligned by Spherical Demons on mean-curvature features (sph_demons.h); each
   prototype vertex is read back on each subject. One mesh per input, the prototype's
   connectivity, and qc.json. Label volumes are groomed and made genus 0 by simplex_mesh.h (through
   cli_load_surface_groomed): the headers stay independent, this file composes them. */
#define _POSIX_C_SOURCE 200809L
#include "cli.h"
#include "jobs.h"
#include "shape_io.h"
#define SPH_DEMONS_IMPLEMENTATION
#include "sph_demons.h"
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>

enum { DM_DEMONS = 0, DM_UNIFORM = 1 };

typedef struct dm_opts {
    const char *out, *tmpl, *landmarks, *ext;
    int method, groom, no_place;
    int area;                     /* 1 (default): area correction of every conformal map (--area-correction) */
    int prealign;                 /* 1: subject sphere turned onto the reference's by closest points (--sphere-align) */
    size_t count, jobs, key_count;
    double rot_deg;               /* demons' first rotation search, +- degrees (0 = the header's 30) */
} dm_opts;

/* The reference and what was built on it. */
typedef struct dm_ref {
    cli_surf s;
    double *sphere;               /* 3 nv: its conformal map (area-corrected with area) */
    sphd_map_info map;
    sphd_area_info area_info;
    int area;                     /* 1: spheres area-corrected (--area-correction on) */
    int area_used;                /* the reference's correction ran (0: off, or a map it refused) */
    int prealign;                 /* 1: --sphere-align closest */
    uint32_t *ids;                /* n: the prototype's vertices as reference vertex ids */
    uint32_t *tris;               /* 3 nt: the prototype's connectivity */
    size_t n, nt;
    uint32_t *keys;               /* key landmarks (reference ids), nkeys */
    size_t nkeys;
    const char *key_source;       /* "file", "curvature" */
    int no_place;                 /* 1: no pose normalisation (--no-placement) */
    double rot_deg;
    double qem_max_error;
    int uniform_qem;              /* uniform: the triangulation came from QEM (hull failed) */
} dm_ref;

static void dm_ref_free(dm_ref *r)
{
    cli_surf_free(&r->s);
    free(r->sphere); free(r->ids); free(r->tris); free(r->keys);
    memset(r, 0, sizeof *r);
}

/* ---- key landmarks ------------------------------------------------------------------------- */

static uint32_t dm_nearest_vertex(const cli_surf *s, const double p[3])
{
    size_t i, best = 0;
    double bd = HUGE_VAL;
    for (i = 0; i < s->nv; i++) {
        double dx = s->v[3 * i] - p[0], dy = s->v[3 * i + 1] - p[1], dz = s->v[3 * i + 2] - p[2];
        double d = dx * dx + dy * dy + dz * dz;
        if (d < bd) { bd = d; best = i; }
    }
    return (uint32_t)best;
}

static int dm_has(const uint32_t *a, size_t n, uint32_t v)
{
    size_t i;
    for (i = 0; i < n; i++) if (a[i] == v) return 1;
    return 0;
}

/* A file of key landmarks: one per line, a vertex id of the reference (one integer) or a point
   (three numbers, mm; the nearest reference vertex is taken). '#' starts a comment. */
static int dm_read_landmarks(const char *path, const cli_surf *s, uint32_t **ids, size_t *n, char *err, size_t en)
{
    FILE *f = fopen(path, "r");
    char line[1024];
    size_t cap = 0, ln = 0;
    *ids = NULL; *n = 0;
    if (!f) { snprintf(err, en, "%s: %s", path, strerror(errno)); return -1; }
    while (fgets(line, sizeof line, f)) {
        double v[4];
        char *p = line, *e;
        int k = 0;
        uint32_t id;
        ln++;
        if (strchr(line, '#')) *strchr(line, '#') = 0;
        while (k < 4) {
            v[k] = strtod(p, &e);
            if (e == p) break;
            if (!isfinite(v[k])) { snprintf(err, en, "%s:%lu: not a finite number", path, (unsigned long)ln); fclose(f); return -1; }
            p = e; k++;
            while (*p == ' ' || *p == '\t' || *p == ',') p++;
        }
        while (*p == ' ' || *p == '\t' || *p == '\r' || *p == '\n') p++;
        if (k == 0 && !*p) continue;
        if (*p || (k != 1 && k != 3)) {
            snprintf(err, en, "%s:%lu: expected a vertex id or three coordinates", path, (unsigned long)ln);
            fclose(f); return -1;
        }
        if (k == 1) {
            if (v[0] < 0 || v[0] != floor(v[0]) || v[0] >= (double)s->nv) {
                snprintf(err, en, "%s:%lu: vertex id %g outside 0..%lu of the reference", path, (unsigned long)ln, v[0],
                         (unsigned long)s->nv - 1);
                fclose(f); return -1;
            }
            id = (uint32_t)v[0];
        } else id = dm_nearest_vertex(s, v);
        if (dm_has(*ids, *n, id)) continue;   /* two lines naming one vertex: one landmark */
        if (*n == cap) {
            size_t nc = cap ? 2 * cap : 16;
            uint32_t *t = (uint32_t *)realloc(*ids, nc * sizeof *t);
            if (!t) { snprintf(err, en, "out of memory"); fclose(f); return -1; }
            *ids = t; cap = nc;
        }
        (*ids)[(*n)++] = id;
    }
    fclose(f);
    if (!*n) { snprintf(err, en, "%s: no landmark in the file", path); return -1; }
    return 0;
}

/* ---- the reference and its prototype ------------------------------------------------------- */

/* Area correction of a conformal map in place (sph_demons.h's Moser steps, as --method spharm):
   the conformal map crams elongated parts (the bone's shaft) into a small cap that the demons'
   icosphere levels do not resolve. Returns 1 when the sphere was corrected, 0 when the
   correction refused the map (inverted triangles left by the map): the conformal sphere stays. */
static int dm_area_correct(double *sphere, sphd_area_info *ai, const double *v, size_t nv, const uint32_t *t, size_t nt)
{
    double *tmp = (double *)malloc(sizeof(double) * 3 * nv);
    int ok;
    memset(ai, 0, sizeof *ai);
    if (!tmp) return 0;
    memcpy(tmp, sphere, sizeof(double) * 3 * nv);
    ok = sphd_area_correct(tmp, ai, v, nv, t, nt, NULL, NULL) == SPHD_OK && ai->flipped == 0;
    if (ok) memcpy(sphere, tmp, sizeof(double) * 3 * nv);
    free(tmp);
    return ok;
}

static int dm_build_reference(dm_ref *r, const dm_opts *o, char *err, size_t en)
{
    sphd_map_params mp;
    sphd_result sr;
    r->sphere = (double *)malloc(sizeof(double) * 3 * r->s.nv);
    if (!r->sphere) { snprintf(err, en, "out of memory"); return -1; }
    memset(&mp, 0, sizeof mp);
    sr = sphd_conformal_map(r->sphere, &r->map, r->s.v, r->s.nv, r->s.t, r->s.nt, &mp, NULL);
    /* NOCONVERGE: the sphere is written with a few inverted triangles (map.flipped, in qc.json);
       sphd_transfer accepts up to 1% of them */
    if (sr != SPHD_OK && sr != SPHD_ERR_NOCONVERGE) {
        char d[256];
        if (sr == SPHD_ERR_TOPOLOGY) snprintf(err, en, "spherical map: %s", sphd_topology_describe(&r->map.topo, d, sizeof d));
        else snprintf(err, en, "spherical map: %s", sphd_result_string(sr));
        return -1;
    }
    /* the landmarks are reference vertex ids, so their sphere points (uniform's triangulation,
       the transfer's read-back) follow the corrected sphere */
    if (r->area) r->area_used = dm_area_correct(r->sphere, &r->area_info, r->s.v, r->s.nv, r->s.t, r->s.nt);
    if (o->count > r->s.nv) { snprintf(err, en, "--count %lu exceeds the reference's %lu vertices", (unsigned long)o->count, (unsigned long)r->s.nv); return -1; }
    if (o->landmarks) {
        if (dm_read_landmarks(o->landmarks, &r->s, &r->keys, &r->nkeys, err, en)) return -1;
        r->key_source = "file";
    } else {
        /* without a file: extreme mean curvature, spread out (sph_demons.h) */
        r->keys = (uint32_t *)malloc(sizeof(uint32_t) * (o->key_count ? o->key_count : 1));
        if (!r->keys || sphd_curvature_landmarks(r->keys, &r->nkeys, r->s.v, r->s.nv, r->s.t, r->s.nt, o->key_count, NULL) != SPHD_OK ||
            !r->nkeys) { snprintf(err, en, "cannot choose key landmarks by curvature"); return -1; }
        r->key_source = "curvature";
    }
    if (r->nkeys > o->count) { snprintf(err, en, "%lu key landmarks but --count %lu", (unsigned long)r->nkeys, (unsigned long)o->count); return -1; }
    if (o->method == DM_DEMONS) {
        sphd_mesh pm;
        sphd_qem_params qp;
        sphd_qem_info qi;
        size_t i;
        memset(&pm, 0, sizeof pm); memset(&qp, 0, sizeof qp); memset(&qi, 0, sizeof qi);
        qp.target_vertices = o->count;
        qp.placement = SPHD_QEM_ENDPOINT;   /* every landmark is a point of the reference surface */
        sr = sphd_qem_simplify(&pm, &qi, r->s.v, r->s.nv, r->s.t, r->s.nt, r->keys, r->nkeys, &qp, NULL);
        if (sr != SPHD_OK) { snprintf(err, en, "QEM prototype: %s", sphd_result_string(sr)); return -1; }
        r->n = pm.nv; r->nt = pm.nt;
        r->ids = (uint32_t *)malloc(sizeof(uint32_t) * (pm.nv ? pm.nv : 1));
        r->tris = (uint32_t *)malloc(sizeof(uint32_t) * 3 * (pm.nt ? pm.nt : 1));
        if (!r->ids || !r->tris) { sphd_mesh_free(&pm); snprintf(err, en, "out of memory"); return -1; }
        for (i = 0; i < pm.nv; i++) {
            if (!pm.source || pm.source[i] == SPHD_NONE) { sphd_mesh_free(&pm); snprintf(err, en, "QEM prototype: a vertex is not a reference vertex"); return -1; }
            r->ids[i] = pm.source[i];
        }
        memcpy(r->tris, pm.tris, sizeof(uint32_t) * 3 * pm.nt);
        r->qem_max_error = qi.max_error;
        sphd_mesh_free(&pm);
        for (i = 0; i < r->nkeys; i++)
            if (!dm_has(r->ids, r->n, r->keys[i])) { snprintf(err, en, "QEM prototype lost key landmark %lu", (unsigned long)r->keys[i]); return -1; }
    } else {
        double *sp;
        size_t i, hull_nt = 0;
        r->n = o->count; r->nt = 2 * o->count - 4;
        r->ids = (uint32_t *)malloc(sizeof(uint32_t) * r->n);
        r->tris = (uint32_t *)malloc(sizeof(uint32_t) * 3 * r->nt);
        sp = (double *)malloc(sizeof(double) * 3 * r->n);
        if (!r->ids || !r->tris || !sp) { free(sp); snprintf(err, en, "out of memory"); return -1; }
        /* the uniform baseline: farthest points and their spherical Delaunay triangulation */
        if (sphd_farthest_points(r->ids, r->s.v, r->s.nv, r->keys, r->nkeys, r->n, NULL) != SPHD_OK) { free(sp); snprintf(err, en, "fewer distinct reference points than --count"); return -1; }
        for (i = 0; i < r->n; i++) memcpy(sp + 3 * i, r->sphere + 3 * (size_t)r->ids[i], 3 * sizeof(double));
        if (sphd_sphere_delaunay(r->tris, &hull_nt, sp, r->n, NULL) != SPHD_OK || hull_nt != r->nt) {
            /* two landmarks (nearly) on one point of the sphere: their triangulation comes
               instead from QEM with every landmark locked, collapsing all other vertices (the
               surface's own connectivity; genus kept by the link condition) */
            sphd_mesh pm;
            sphd_qem_params qp;
            sphd_qem_info qi;
            memset(&pm, 0, sizeof pm); memset(&qp, 0, sizeof qp); memset(&qi, 0, sizeof qi);
            qp.target_vertices = r->n;
            qp.placement = SPHD_QEM_ENDPOINT;
            if (sphd_qem_simplify(&pm, &qi, r->s.v, r->s.nv, r->s.t, r->s.nt, r->ids, r->n, &qp, NULL) != SPHD_OK ||
                pm.nv != r->n || pm.nt != r->nt || !pm.source) {
                sphd_mesh_free(&pm); free(sp);
                snprintf(err, en, "uniform prototype: the landmarks' spherical triangulation failed (points too close on the sphere) and QEM stopped above %lu vertices", (unsigned long)r->n);
                return -1;
            }
            /* QEM renumbers: the landmarks in its order */
            for (i = 0; i < pm.nv; i++) r->ids[i] = pm.source[i];
            memcpy(r->tris, pm.tris, sizeof(uint32_t) * 3 * pm.nt);
            r->uniform_qem = 1;
            sphd_mesh_free(&pm);
        }
        free(sp);
    }
    return 0;
}

/* ---- one subject --------------------------------------------------------------------------- */

/* --sphere-align closest: turn the subject's sphere so that, at the prototype's vertices, the
   sphere point of the nearest subject vertex (both surfaces in the reference's frame after the
   placement) lands on the reference's sphere point: a start for the demons near the
   closest-point answer instead of the maps' own orientation (on the suite's bone the demons'
   rotation search turned the conformal spheres by 14-40 degrees). Experimental, default off:
   mixed on the tune split (docs/sph_demons.md). The rotation is Horn's (1987) unit quaternion, the top eigenvector of his 4x4
   matrix. Returns the turn in degrees. */
static double dm_sphere_prealign(double *sphere, const double *sv, size_t nv, const dm_ref *r)
{
    double S[9], N[16], w[4], V[16], q[4], R[9], n2;
    size_t i, j, best = 0;
    int a, b;
    memset(S, 0, sizeof S);
    for (i = 0; i < r->n; i++) {
        const double *p = r->s.v + 3 * (size_t)r->ids[i], *rs = r->sphere + 3 * (size_t)r->ids[i], *ss;
        double bd = HUGE_VAL;
        size_t bj = 0;
        for (j = 0; j < nv; j++) {
            double dx = sv[3 * j] - p[0], dy = sv[3 * j + 1] - p[1], dz = sv[3 * j + 2] - p[2], d = dx * dx + dy * dy + dz * dz;
            if (d < bd) { bd = d; bj = j; }
        }
        ss = sphere + 3 * bj;
        for (a = 0; a < 3; a++) for (b = 0; b < 3; b++) S[3 * a + b] += ss[a] * rs[b];   /* S_ab = sum a_a b_b */
    }
    N[0] = S[0] + S[4] + S[8]; N[1] = S[5] - S[7]; N[2] = S[6] - S[2]; N[3] = S[1] - S[3];
    N[5] = S[0] - S[4] - S[8]; N[6] = S[1] + S[3]; N[7] = S[6] + S[2];
    N[10] = -S[0] + S[4] - S[8]; N[11] = S[5] + S[7];
    N[15] = -S[0] - S[4] + S[8];
    N[4] = N[1]; N[8] = N[2]; N[12] = N[3]; N[9] = N[6]; N[13] = N[7]; N[14] = N[11];
    cli_jacobi(N, 4, w, V);
    for (a = 1; a < 4; a++) if (w[a] > w[best]) best = (size_t)a;
    for (a = 0; a < 4; a++) q[a] = V[4 * a + best];   /* column best */
    n2 = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    if (!(n2 > 0)) return 0;
    for (a = 0; a < 4; a++) q[a] /= n2;
    if (q[0] < 0) for (a = 0; a < 4; a++) q[a] = -q[a];
    R[0] = q[0] * q[0] + q[1] * q[1] - q[2] * q[2] - q[3] * q[3];
    R[1] = 2 * (q[1] * q[2] - q[0] * q[3]); R[2] = 2 * (q[1] * q[3] + q[0] * q[2]);
    R[3] = 2 * (q[1] * q[2] + q[0] * q[3]);
    R[4] = q[0] * q[0] - q[1] * q[1] + q[2] * q[2] - q[3] * q[3];
    R[5] = 2 * (q[2] * q[3] - q[0] * q[1]); R[6] = 2 * (q[1] * q[3] - q[0] * q[2]);
    R[7] = 2 * (q[2] * q[3] + q[0] * q[1]);
    R[8] = q[0] * q[0] - q[1] * q[1] - q[2] * q[2] + q[3] * q[3];
    for (i = 0; i < nv; i++) {
        double *x = sphere + 3 * i, y[3], l;
        for (a = 0; a < 3; a++) y[a] = R[3 * a] * x[0] + R[3 * a + 1] * x[1] + R[3 * a + 2] * x[2];
        l = sqrt(y[0] * y[0] + y[1] * y[1] + y[2] * y[2]);
        for (a = 0; a < 3; a++) x[a] = y[a] / l;
    }
    return 2 * acos(q[0] < 1 ? q[0] : 1) * 180 / 3.14159265358979323846;
}

typedef struct dm_result {
    int ok;
    double seconds;
    cli_place_result place;       /* the reference placed on the subject (pose normalisation) */
    sphd_map_info map;
    sphd_area_info area;
    int area_used;
    double prealign_deg;          /* the turn --sphere-align closest gave the subject's sphere */
    sphd_demons_info demons;
    char err[200];
} dm_result;   /* followed by 3 n doubles when ok */

typedef struct dm_ctx {
    const dm_ref *ref;
    const cli_surf *subj;
    char **argv;
    size_t ref_index;             /* the input that is the reference, (size_t)-1 = none */
} dm_ctx;

/* in = row-major 4x4 affine (last row 0 0 0 1); out = its inverse; 0, or -1 when singular */
static int dm_affine_inverse(const double T[16], double out[16])
{
    double a = T[0], b = T[1], c = T[2], d = T[4], e = T[5], f = T[6], g = T[8], h = T[9], i = T[10];
    double det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g), m[9];
    int r;
    if (!(fabs(det) > 1e-300) || !isfinite(det)) return -1;
    m[0] = (e * i - f * h) / det; m[1] = (c * h - b * i) / det; m[2] = (b * f - c * e) / det;
    m[3] = (f * g - d * i) / det; m[4] = (a * i - c * g) / det; m[5] = (c * d - a * f) / det;
    m[6] = (d * h - e * g) / det; m[7] = (b * g - a * h) / det; m[8] = (a * e - b * d) / det;
    memset(out, 0, 16 * sizeof(double));
    for (r = 0; r < 3; r++) {
        out[4 * r] = m[3 * r]; out[4 * r + 1] = m[3 * r + 1]; out[4 * r + 2] = m[3 * r + 2];
        out[4 * r + 3] = -(m[3 * r] * T[3] + m[3 * r + 1] * T[7] + m[3 * r + 2] * T[11]);
    }
    out[15] = 1;
    return 0;
}

static int dm_subject(size_t k, void *user, void **out, size_t *bytes)
{
    const dm_ctx *c = (const dm_ctx *)user;
    const dm_ref *r = c->ref;
    const cli_surf *s = &c->subj[k];
    size_t sz = sizeof(dm_result) + sizeof(double) * 3 * r->n, i;
    unsigned char *buf = (unsigned char *)calloc(1, sz);
    dm_result *res = (dm_result *)buf;
    double *pts = (double *)(buf + sizeof(dm_result)), t0 = cli_now(), *sphere = NULL;
    sphd_result sr;
    *out = NULL; *bytes = 0;
    if (!buf) return -1;
    *out = buf; *bytes = sizeof(dm_result);
    if (k == c->ref_index) {   /* the reference's own landmarks are its prototype vertices */
        for (i = 0; i < r->n; i++) memcpy(pts + 3 * i, r->s.v + 3 * (size_t)r->ids[i], 3 * sizeof(double));
        res->map = r->map;
        res->area = r->area_info; res->area_used = r->area_used;
    } else {
        sphd_surface fs, ms;
        sphd_map_params mp;
        double Tinv[16], *sv;
        sphere = (double *)malloc(sizeof(double) * 3 * s->nv);
        sv = (double *)malloc(sizeof(double) * 3 * s->nv);
        if (!sphere || !sv) { free(sphere); free(sv); snprintf(res->err, sizeof res->err, "out of memory"); return -1; }
        /* Pose normalisation: the conformal map turns each sphere to its surface's directions
           (sphd_conformal_map's default), so both surfaces must first share a frame. The
           reference is placed on the subject by the placement every method shares (place.c:
           several starts, GMM-L2, chamfer-chosen) and the subject is mapped in the reference's
           frame; without it, elongated shapes (the suite's bone) came out turned end over end
           (tune seed 1: 45 mm, rotation 53-78 deg). */
        if (r->no_place) memcpy(sv, s->v, sizeof(double) * 3 * s->nv);
        else {
            char pe[160];
            if (cli_place(&res->place, r->s.v, r->s.nv, s->v, s->nv, CLI_PLACE_MULTI, pe, sizeof pe) ||
                dm_affine_inverse(res->place.T, Tinv)) {
                snprintf(res->err, sizeof res->err, "placement: %s", pe[0] ? pe : "singular transform");
                free(sphere); free(sv); return -1;
            }
            cli_apply_affine(sv, s->v, s->nv, Tinv);
        }
        memset(&mp, 0, sizeof mp);
        sr = sphd_conformal_map(sphere, &res->map, sv, s->nv, s->t, s->nt, &mp, NULL);
        if (sr != SPHD_OK && sr != SPHD_ERR_NOCONVERGE) {   /* NOCONVERGE: as for the reference */
            char d[160];
            if (sr == SPHD_ERR_TOPOLOGY) snprintf(res->err, sizeof res->err, "spherical map: %s", sphd_topology_describe(&res->map.topo, d, sizeof d));
            else snprintf(res->err, sizeof res->err, "spherical map: %s", sphd_result_string(sr));
            free(sphere); free(sv); return -1;
        }
        if (r->area) res->area_used = dm_area_correct(sphere, &res->area, sv, s->nv, s->t, s->nt);
        if (r->prealign) res->prealign_deg = dm_sphere_prealign(sphere, sv, s->nv, r);
        memset(&fs, 0, sizeof fs); memset(&ms, 0, sizeof ms);
        fs.verts = r->s.v; fs.sphere = r->sphere; fs.nv = r->s.nv; fs.tris = r->s.t; fs.nt = r->s.nt;
        ms.verts = sv; ms.sphere = sphere; ms.nv = s->nv; ms.tris = s->t; ms.nt = s->nt;
        {
            sphd_transfer_info ti;
            memset(&ti, 0, sizeof ti);
            sphd_demons_params dp;
            memset(&dp, 0, sizeof dp);
            dp.rot_range_deg = r->rot_deg;
            sr = sphd_transfer(pts, NULL, NULL, &ti, &fs, r->ids, r->n, &ms, &dp, NULL);
            res->demons = ti.demons;
        }
        free(sphere); free(sv);
        if (sr != SPHD_OK) { snprintf(res->err, sizeof res->err, "spherical demons: %s", sphd_result_string(sr)); return -1; }
        if (!r->no_place) cli_apply_affine(pts, pts, r->n, res->place.T);   /* back to the subject's frame */
    }
    res->ok = 1;
    res->seconds = cli_now() - t0;
    *bytes = sz;
    cli_progress("  %s: ok, %.2f s\n", c->argv[k], res->seconds);
    return 0;
}

/* ---- the command --------------------------------------------------------------------------- */

static int dm_load_reference(const char *path, int groom, cli_surf *s)
{
    return cli_load_surface_groomed("correspond", path, s, groom, groom);
}

/* inside a "sphere" object: the area correction after the conformal map (the fields above are
   the conformal map's) */
static void dm_json_area(FILE *qc, int used, const sphd_area_info *a)
{
    fprintf(qc, ", \"area_corrected\": %s", used ? "true" : "false");
    if (used)
        fprintf(qc, ", \"corrected_area_log_mean\": %.4g, \"corrected_area_log_max\": %.4g, \"corrected_angle_mean_deg\": %.4g, \"area_steps\": %u",
                a->area_log_mean, a->area_log_max, a->angle_mean_deg, a->iters);
}

static void dm_write_qc(FILE *qc, const dm_opts *o, const dm_ref *r, const char *ref_path, const char *ref_choice,
                        int passes, char **argv, size_t K, const dm_result *const *res, const cli_surf *subj,
                        const char *const *errs, const cli_qc *q, const char *const *flags, int failures, size_t flagged)
{
    size_t k, i;
    fprintf(qc, "{\n  \"method\": \"%s\",\n  \"template\": ", o->method == DM_DEMONS ? "demons" : "uniform");
    cli_json_string(qc, ref_path);   /* "template" as in the other methods' qc.json: the reference */
    fprintf(qc, ",\n  \"reference_choice\": \"%s\",\n  \"passes\": %d,\n", ref_choice, passes);
    fprintf(qc, "  \"area_correction\": \"%s\",\n  \"sphere_align\": \"%s\",\n", o->area ? "on" : "off", o->prealign ? "closest" : "map");
    fprintf(qc, "  \"reference_sphere\": {\"angle_mean_deg\": %.4g, \"angle_max_deg\": %.4g, \"area_log_mean\": %.4g, \"flipped\": %lu",
            r->map.angle_mean_deg, r->map.angle_max_deg, r->map.area_log_mean, (unsigned long)r->map.flipped);
    if (o->area) dm_json_area(qc, r->area_used, &r->area_info);
    fprintf(qc, "},\n");
    fprintf(qc, "  \"landmarks\": %lu,\n  \"prototype_triangles\": %lu,\n  \"prototype\": \"%s\",\n",
            (unsigned long)r->n, (unsigned long)r->nt, o->method == DM_DEMONS ? "QEM, key landmarks locked, endpoint placement" :
            r->uniform_qem ? "farthest-point sampling, triangulated by QEM with every landmark locked" :
            "farthest-point sampling, spherical Delaunay triangulation");
    if (o->method == DM_DEMONS) fprintf(qc, "  \"qem_max_error_mm\": %.6g,\n", r->qem_max_error);
    fprintf(qc, "  \"key_landmarks\": {\"source\": \"%s\", \"reference_vertex_ids\": [", r->key_source);
    for (i = 0; i < r->nkeys; i++) fprintf(qc, "%s%lu", i ? ", " : "", (unsigned long)r->keys[i]);
    fprintf(qc, "]},\n  \"grooming\": %s,\n  \"subjects\": [\n",
            o->groom ? "[\"label volumes: largest 6-connected component\", \"fill enclosed cavities\", \"genus 0 (simplex_mesh.h)\"]" : "[]");
    for (k = 0; k < K; k++) {
        char name[512];
        const dm_result *d = res[k];
        cli_basename_noext(name, sizeof name, argv[k]);
        fprintf(qc, "    {\"input\": "); cli_json_string(qc, argv[k]);
        fprintf(qc, ", \"name\": "); cli_json_string(qc, name);
        fprintf(qc, ", \"input_kind\": \"%s\"", cli_is_volume_path(argv[k]) ? (o->groom ? "label volume, groomed, genus 0" : "label volume") : "mesh");
        if (subj[k].v) fprintf(qc, ", \"surface_vertices\": %lu, \"surface_triangles\": %lu", (unsigned long)subj[k].nv, (unsigned long)subj[k].nt);
        if (d && d->map.topo.nt)
            fprintf(qc, ", \"surface_euler\": %ld, \"surface_genus\": %ld, \"surface_components\": %lu",
                    d->map.topo.euler, d->map.topo.genus, (unsigned long)d->map.topo.components);
        if (d && d->ok) {
            fprintf(qc, ", \"output\": \"%s%s\"", name, o->ext);
            if (!o->no_place && d->place.desc[0]) {
                char pj[1024];
                cli_place_json(pj, sizeof pj, &d->place);
                fprintf(qc, ", \"placement\": \"%s\"%s", d->place.desc, pj);
            }
            fprintf(qc, ", \"sphere\": {\"angle_mean_deg\": %.4g, \"angle_max_deg\": %.4g, \"area_log_mean\": %.4g, \"flipped\": %lu",
                    d->map.angle_mean_deg, d->map.angle_max_deg, d->map.area_log_mean, (unsigned long)d->map.flipped);
            if (o->area) dm_json_area(qc, d->area_used, &d->area);
            if (o->prealign) fprintf(qc, ", \"closest_point_turn_deg\": %.4g", d->prealign_deg);
            fprintf(qc, "}");
            fprintf(qc, ", \"demons\": {\"levels\": %u, \"cost_start\": [", d->demons.nlevels);
            for (i = 0; i < d->demons.nlevels; i++) fprintf(qc, "%s%.4g", i ? ", " : "", d->demons.cost_start[i]);
            fprintf(qc, "], \"cost_end\": [");
            for (i = 0; i < d->demons.nlevels; i++) fprintf(qc, "%s%.4g", i ? ", " : "", d->demons.cost_end[i]);
            fprintf(qc, "], \"rotation_deg\": [");
            for (i = 0; i < d->demons.nlevels; i++) fprintf(qc, "%s%.4g", i ? ", " : "", d->demons.rotation_deg[i]);
            fprintf(qc, "], \"flipped\": %lu}", (unsigned long)d->demons.flipped);
            if (q[k].valid)
                fprintf(qc, ", \"mean_distance_mm\": %.4g, \"written_p95_distance_mm\": %.4g, \"written_max_distance_mm\": %.4g, \"written_flipped_faces\": %lu, \"written_degenerate_faces\": %lu",
                        q[k].mean_mm, q[k].p95_mm, q[k].max_mm, (unsigned long)q[k].flipped, (unsigned long)q[k].degenerate);
            fprintf(qc, ", \"seconds\": %.3f", d->seconds);
        }
        fprintf(qc, ", \"flags\": "); cli_json_string(qc, flags[k] ? flags[k] : "");
        fprintf(qc, ", \"error\": ");
        if (d && d->ok) fprintf(qc, "null"); else cli_json_string(qc, errs[k] ? errs[k] : "failed");
        fprintf(qc, "}%s\n", k + 1 < K ? "," : "");
    }
    fprintf(qc, "  ],\n  \"failures\": %d,\n  \"flagged\": %lu\n}\n", failures, (unsigned long)flagged);
}

static int dm_run(int K_, char **argv, const dm_opts *o)
{
    size_t K = (size_t)K_, k, tk = 0, pass, passes = 1, flagged = 0;
    cli_subjects S;
    int mem = cli_subjects_init(&S, K), rc = CLI_EFAIL, failures = 0;
    cli_surf *subj = S.subj;
    dm_result **res = (dm_result **)calloc(K ? K : 1, sizeof *res);
    char **errs = S.errs, **flags = S.flags;
    int *rcs = S.rcs, *ok = S.ok;
    void **outs = S.outs;
    size_t *bytes = S.bytes;
    unsigned char *skip = S.skip;
    cli_qc *q = S.q;
    double *X = NULL;
    dm_ref ref;
    const char *ref_path = NULL, *ref_choice = "given";
    char err[400], work[4200], path[4200], qcpath[4200], qctmp[4300];
    FILE *qc = NULL;
    memset(&ref, 0, sizeof ref);
    if (mem || !res) { fprintf(stderr, "ssm correspond: out of memory\n"); goto done; }
    if (cli_mkdirs(o->out)) { fprintf(stderr, "ssm correspond: %s: cannot create directory\n", o->out); goto done; }
    cli_subjects_load(&S, argv, o->groom, NULL);
    if (o->tmpl) ref_path = o->tmpl;
    else {
        for (tk = 0; tk < K && skip[tk]; tk++) {}
        if (tk == K) { fprintf(stderr, "ssm correspond: no readable input\n"); goto done; }
        ref_path = argv[tk];
        /* pass 1 with the first readable input, pass 2 with the one nearest the mean (ids in a
           landmark file name the first input's vertices: then one pass) */
        passes = K > 2 && !o->landmarks ? 2 : 1;
        ref_choice = passes == 2 ? "first input, then the input nearest the mean" : "first input";
    }
    if (cli_join(work, sizeof work, o->out, ".demons_work", "")) { fprintf(stderr, "ssm correspond: %s: path too long\n", o->out); goto done; }
    for (pass = 0; pass < passes; pass++) {
        dm_ctx c;
        dm_ref_free(&ref);
        if (dm_load_reference(ref_path, o->groom, &ref.s)) goto done;
        ref.no_place = o->no_place; ref.rot_deg = o->rot_deg; ref.area = o->area; ref.prealign = o->prealign;
        if (dm_build_reference(&ref, o, err, sizeof err)) { fprintf(stderr, "ssm correspond: reference %s: %s\n", ref_path, err); goto done; }
        cli_progress("ssm correspond: pass %lu/%lu, reference %s (%lu vertices), prototype %lu landmarks (%lu key, %s)\n",
                     (unsigned long)pass + 1, (unsigned long)passes, ref_path, (unsigned long)ref.s.nv, (unsigned long)ref.n,
                     (unsigned long)ref.nkeys, ref.key_source);
        c.ref = &ref; c.subj = subj; c.argv = argv; c.ref_index = o->tmpl ? (size_t)-1 : tk;
        if (o->tmpl) for (k = 0; k < K; k++) if (!strcmp(argv[k], o->tmpl)) { c.ref_index = k; break; }
        for (k = 0; k < K; k++) { free(outs[k]); outs[k] = NULL; }
        if (cli_run_jobs(K, o->jobs, work, skip, dm_subject, &c, rcs, outs, bytes)) { fprintf(stderr, "ssm correspond: cannot start the workers\n"); goto done; }
        free(X);
        X = (double *)calloc(3 * ref.n * K, sizeof(double));
        if (!X) { fprintf(stderr, "ssm correspond: out of memory\n"); goto done; }
        for (k = 0; k < K; k++) {
            res[k] = bytes[k] >= sizeof(dm_result) ? (dm_result *)outs[k] : NULL;
            ok[k] = res[k] && res[k]->ok && bytes[k] == sizeof(dm_result) + sizeof(double) * 3 * ref.n;
            if (ok[k]) memcpy(X + 3 * ref.n * k, (const unsigned char *)outs[k] + sizeof(dm_result), sizeof(double) * 3 * ref.n);
            if (!skip[k]) { free(errs[k]); errs[k] = ok[k] ? NULL : strdup(res[k] && res[k]->err[0] ? res[k]->err : "the worker ended without a result"); }
        }
        if (pass + 1 < passes) {
            size_t nk = cli_nearest_to_mean(X, K, ref.n, ok);
            if (nk >= K || nk == tk) { passes = pass + 1; ref_choice = "first input (also the one nearest the mean)"; break; }
            tk = nk; ref_path = argv[tk];
        }
    }
    for (k = 0; k < K; k++) {
        char name[512], fl[400];
        cli_basename_noext(name, sizeof name, argv[k]);
        if (ok[k]) {
            if (cli_join(path, sizeof path, o->out, name, o->ext) ||
                cli_write_surface("correspond", path, X + 3 * ref.n * k, ref.n, ref.tris, ref.nt)) {
                ok[k] = 0; free(errs[k]); errs[k] = strdup("could not write the output mesh");
            } else {
                size_t used;
                cli_qc_mesh(X + 3 * ref.n * k, ref.n, ref.tris, ref.nt, &subj[k], &q[k]);
                cli_qc_flags(&q[k], 0, 0, res[k]->map.topo.genus, res[k]->map.topo.components, 0, fl, sizeof fl);
                used = strlen(fl);
                if (res[k]->map.flipped && used + 40 < sizeof fl)
                    used += (size_t)snprintf(fl + used, sizeof fl - used, "%s%lu triangles flipped on the sphere", used ? "; " : "", (unsigned long)res[k]->map.flipped);
                if (res[k]->demons.flipped && used + 40 < sizeof fl)
                    used += (size_t)snprintf(fl + used, sizeof fl - used, "%s%lu warp triangles folded", used ? "; " : "", (unsigned long)res[k]->demons.flipped);
                /* a sphere the correction refused (inverted triangles of the map) stays conformal,
                   unlike the others: its transfer is less reliable */
                if (o->area && !res[k]->area_used && used + 60 < sizeof fl)
                    snprintf(fl + used, sizeof fl - used, "%sarea correction refused the sphere (conformal kept)", used ? "; " : "");
                if (fl[0]) { flags[k] = strdup(fl); flagged++; }
            }
        }
        if (!ok[k]) failures++;
    }
    if (!(qc = cli_qc_open("correspond", o->out, qcpath, sizeof qcpath, qctmp, sizeof qctmp))) goto done;
    {
        const dm_result **cres = (const dm_result **)calloc(K, sizeof *cres);
        if (!cres) { fprintf(stderr, "ssm correspond: out of memory\n"); goto done; }
        for (k = 0; k < K; k++) cres[k] = res[k];
        dm_write_qc(qc, o, &ref, ref_path, ref_choice, (int)passes, argv, K, cres, subj, (const char *const *)errs, q,
                    (const char *const *)flags, failures, flagged);
        free(cres);
    }
    {
        int qrc = cli_qc_close("correspond", qc, qctmp, qcpath, failures, (long)flagged, K);
        qc = NULL;
        if (qrc) goto done;
    }
    rc = failures ? CLI_EFAIL : CLI_OK;
done:
    if (qc) { fclose(qc); remove(qctmp); }
    cli_subjects_free(&S);
    dm_ref_free(&ref);
    free(res); free(X);
    return rc;
}

static void dm_usage(void)
{
    fprintf(stderr, "usage: ssm correspond --method demons|uniform [--template VOLUME|MESH] [--landmarks FILE] [--count N]\n"
                    "                      [--key-landmarks K] [--format vtk|ply|...] [--jobs N] [--no-groom] [--no-placement]\n"
                    "                      [--area-correction on|off] [--sphere-align map|closest] [--rotation-search DEG]\n"
                    "                      --out DIR INPUT...\n"
                    "       demons: QEM prototype of the reference with the key landmarks locked; uniform: farthest-point\n"
                    "       landmarks on the reference (the seed's baseline). Both transfer by spherical conformal maps\n"
                    "       aligned by Spherical Demons. --count: landmarks (default 642; the seed used 642, 162, 42).\n"
                    "       --landmarks FILE: one key landmark per line, a reference vertex id or x y z (mm); without it\n"
                    "       K (default 8) are chosen by curvature. Reference: --template, else the input nearest the mean.\n"
                    "       INPUT: closed genus-0 meshes or label volumes (groomed, made genus 0). Writes DIR/<name>.vtk\n"
                    "       (the prototype's connectivity) and DIR/qc.json. Each subject is first put in the reference's frame\n"
                    "       by the shared placement (GMM-L2, several starts); --no-placement maps it as it lies.\n"
                    "       --rotation-search DEG: demons' first rotation search (default 30; 90 and 180 measured worse).\n"
                    "       --area-correction on|off: move every conformal sphere (reference and subjects) so that each\n"
                    "       triangle's share of the sphere is its share of the surface (Moser steps, as --method spharm)\n"
                    "       before the demons (default on; off: the conformal spheres, as before 2026-12-18).\n"
                    "       --sphere-align closest: turn each subject's sphere so that the sphere points of the nearest\n"
                    "       surface points (after the placement) meet the reference's at the landmarks, before the demons;\n"
                    "       map (default): the maps' own orientation (each sphere turned to its surface's directions).\n");
}

int cmd_correspond_sphere(int argc, char **argv, int *handled)
{
    dm_opts o;
    cli_corr_common cc;
    char **files, ext[16];
    int a, nf = 0, rc = CLI_EUSAGE, got;
    static const char *const mine[] = {"demons", "uniform", NULL};
    if (!(*handled = cli_method_is(argc, argv, mine))) return 0;
    memset(&o, 0, sizeof o);
    memset(&cc, 0, sizeof cc);
    cc.groom = 1; cc.jobs = 1; o.count = 642; o.key_count = 8;
    o.area = 1;   /* tune split seed 1, demons mean mm off -> on: bone 38.4 -> 3.1, bean 2.58 -> 1.76, ellipsoid 5.5 -> 3.8 */
    files = (char **)calloc((size_t)argc + 1, sizeof(char *));
    if (!files) { fprintf(stderr, "ssm correspond: out of memory\n"); return CLI_EFAIL; }
    for (a = 0; a < argc; a++) {
        if ((got = cli_corr_option(argc, argv, &a, &cc)) < 0) goto usage;
        else if (got) continue;
        else if (!strcmp(argv[a], "--help")) { dm_usage(); free(files); return CLI_OK; }
        else if (!strcmp(argv[a], "--method") && a + 1 < argc) o.method = !strcmp(argv[++a], "uniform") ? DM_UNIFORM : DM_DEMONS;
        else if (!strcmp(argv[a], "--landmarks") && a + 1 < argc) o.landmarks = argv[++a];
        else if (!strcmp(argv[a], "--no-placement")) o.no_place = 1;
        else if (!strcmp(argv[a], "--area-correction") && a + 1 < argc) {
            a++;
            if (!strcmp(argv[a], "on")) o.area = 1;
            else if (!strcmp(argv[a], "off")) o.area = 0;
            else { fprintf(stderr, "ssm correspond: --area-correction takes on or off, not '%s'\n", argv[a]); goto usage; }
        } else if (!strcmp(argv[a], "--sphere-align") && a + 1 < argc) {
            a++;
            if (!strcmp(argv[a], "closest")) o.prealign = 1;
            else if (!strcmp(argv[a], "map")) o.prealign = 0;
            else { fprintf(stderr, "ssm correspond: --sphere-align takes closest or map, not '%s'\n", argv[a]); goto usage; }
        }
        else if (!strcmp(argv[a], "--rotation-search") && a + 1 < argc) { if (cli_parse_double("--rotation-search", argv[++a], &o.rot_deg) || o.rot_deg < 0 || o.rot_deg > 180) goto usage; }
        else if (!strcmp(argv[a], "--count") && a + 1 < argc) { if (cli_parse_size("--count", argv[++a], &o.count, 4, 1000000)) goto usage; }
        else if (!strcmp(argv[a], "--key-landmarks") && a + 1 < argc) { if (cli_parse_size("--key-landmarks", argv[++a], &o.key_count, 1, 10000)) goto usage; }
        else if (argv[a][0] == '-' && argv[a][1]) { fprintf(stderr, "ssm correspond: option %s is unknown, incomplete or not for --method demons|uniform\n", argv[a]); goto usage; }
        else files[nf++] = argv[a];
    }
    if (cli_corr_options_done(&cc, nf, ext, sizeof ext)) goto usage;
    o.out = cc.out; o.tmpl = cc.tmpl; o.groom = cc.groom; o.jobs = cc.jobs; o.ext = ext;
    rc = dm_run(nf, files, &o);
    free(files);
    return rc;
usage:
    dm_usage();
    free(files);
    return CLI_EUSAGE;
}

/* Two inputs of one base name would write one DIR/<name>.<fmt> (the second silently replacing
   the first): refused before anything runs. Inputs: the arguments naming regular files, but the
   values of --template, --landmarks and --out. */
static int corr_distinct_names(int argc, char **argv)
{
    int a, b;
    char na[512], nb[512];
    struct stat st;
    for (a = 0; a < argc; a++) {
        if (!strcmp(argv[a], "--help") || !strcmp(argv[a], "-h")) return 0;
        if (!strcmp(argv[a], "--template") || !strcmp(argv[a], "--landmarks") || !strcmp(argv[a], "--out")) { a++; continue; }
        if (!strncmp(argv[a], "--", 2) || stat(argv[a], &st) != 0 || !S_ISREG(st.st_mode)) continue;
        cli_basename_noext(na, sizeof na, argv[a]);
        for (b = a + 1; b < argc; b++) {
            if (!strcmp(argv[b], "--template") || !strcmp(argv[b], "--landmarks") || !strcmp(argv[b], "--out")) { b++; continue; }
            if (!strncmp(argv[b], "--", 2) || stat(argv[b], &st) != 0 || !S_ISREG(st.st_mode)) continue;
            cli_basename_noext(nb, sizeof nb, argv[b]);
            if (!strcmp(na, nb)) {
                fprintf(stderr, "ssm correspond: %s and %s have the same name '%s' (one output DIR/%s.<fmt>); give inputs distinct names "
                                "(nothing written)\n", argv[a], argv[b], na, na);
                return -1;
            }
        }
    }
    return 0;
}

int cmd_correspond_all(int argc, char **argv)
{
    int handled = 0, rc;
    cli_run_files rf;
    if (corr_distinct_names(argc, argv)) return CLI_EUSAGE;
    cli_outputs_begin("correspond", argc, argv, &rf);   /* earlier outputs in DIR marked .stale (cli.h) */
    rc = cmd_correspond_sphere(argc, argv, &handled);
    if (!handled) rc = cmd_correspond_spharm(argc, argv, &handled);
    if (!handled) rc = cmd_correspond(argc, argv);
    if (rc == CLI_EUSAGE) cli_outputs_restore(&rf);
    else if (cli_outputs_end("correspond", &rf) && rc == CLI_OK) rc = CLI_EFAIL;   /* the manifest in qc.json */
    return rc;
}
