/* ssm register | correspond --method nicp: mesh-to-mesh registration and correspondence. */
#define _POSIX_C_SOURCE 200809L
#include "cli.h"
#include "jobs.h"
#include "shape_io.h"
#include "gmm_reg.h"
#include "simplex_mesh.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>


int cli_load_surface(const char *cmd, const char *path, cli_surf *s)
{
    return cli_load_surface_groomed(cmd, path, s, 0, 0);
}

int cli_load_surface_groomed(const char *cmd, const char *path, cli_surf *s, int groom, int genus0)
{
    memset(s, 0, sizeof *s);
    if (cli_is_volume_path(path)) {
        cli_surface_opts o;
        memset(&o, 0, sizeof o);
        o.smooth = 10; o.groom = groom; o.genus0 = genus0;
        return cli_surface_from_volume(cmd, path, &o, &s->v, &s->nv, &s->t, &s->nt);
    } else {
        sio_mesh m;
        sio_error e;
        size_t i;
        memset(&m, 0, sizeof m);
        memset(&e, 0, sizeof e);
        if (sio_read_mesh_file(&m, path, &e) != SIO_OK) { fprintf(stderr, "ssm %s: %s: %s\n", cmd, path, e.msg); return -1; }
        if (m.nv < 4 || m.nt < 4) {
            fprintf(stderr, "ssm %s: %s: needs a triangle surface (has %lu points, %lu triangles)\n", cmd, path,
                    (unsigned long)m.nv, (unsigned long)m.nt);
            sio_mesh_free(&m); return -1;
        }
        s->nv = m.nv; s->nt = m.nt;
        s->v = (double *)malloc(sizeof(double) * 3 * m.nv);
        s->t = (uint32_t *)malloc(sizeof(uint32_t) * 3 * m.nt);
        if (!s->v || !s->t) { fprintf(stderr, "ssm %s: out of memory\n", cmd); sio_mesh_free(&m); cli_surf_free(s); return -1; }
        for (i = 0; i < 3 * m.nv; i++) s->v[i] = m.v[i];
        memcpy(s->t, m.t, sizeof(uint32_t) * 3 * m.nt);
        sio_mesh_free(&m);
        return 0;
    }
}

int cli_surf_closed(const cli_surf *s, char *why, size_t n)
{
    smesh_topology tp;
    memset(&tp, 0, sizeof tp);
    if (smesh_mesh_topology(&tp, s->t, s->nt, s->nv, NULL) != SMESH_OK) { snprintf(why, n, "not a valid triangle mesh"); return 0; }
    if (tp.n_boundary_edges == 0 && tp.n_nonmanifold_edges == 0) return 1;
    snprintf(why, n, "%s surface (%lu boundary edges, %lu non-manifold edges); a closed manifold is needed "
                     "(--allow-open takes it as it is)", tp.n_nonmanifold_edges ? "non-manifold" : "open",
             (unsigned long)tp.n_boundary_edges, (unsigned long)tp.n_nonmanifold_edges);
    return 0;
}

void cli_surf_free(cli_surf *s)
{
    free(s->v); free(s->t);
    memset(s, 0, sizeof *s);
}

int cli_write_surface(const char *cmd, const char *path, const double *v, size_t nv, const uint32_t *t, size_t nt)
{
    sio_mesh m;
    sio_error e;
    memset(&m, 0, sizeof m);
    memset(&e, 0, sizeof e);
    m.nv = nv; m.nt = nt; m.v = (double *)v; m.t = (uint32_t *)t;
    if (sio_write_mesh_file(path, &m, SIO_AUTO, &e) != SIO_OK) { fprintf(stderr, "ssm %s: %s: %s\n", cmd, path, e.msg); return -1; }
    return 0;
}

void cli_apply_affine(double *out, const double *in, size_t n, const double T[16])
{
    size_t i;
    for (i = 0; i < n; i++) {
        double x = in[3 * i], y = in[3 * i + 1], z = in[3 * i + 2];
        out[3 * i] = T[0] * x + T[1] * y + T[2] * z + T[3];
        out[3 * i + 1] = T[4] * x + T[5] * y + T[6] * z + T[7];
        out[3 * i + 2] = T[8] * x + T[9] * y + T[10] * z + T[11];
    }
}

enum { M_GMM_RIGID, M_GMM_SIM, M_GMM_AFFINE, M_ICP, M_NICP, M_NAIVE };

/* Registers moving onto fixed; writes moved vertices (moving->nv) and the 4x4 transform of
   the linear stage; stage (optional): seconds of the linear stage and of the NICP / closest-point
   stage. given: *pres already holds the placement (correspond --reflect chose it). Returns 0 or
   prints an error and returns -1. */
static int register_pair(const char *cmd, const char *name, int method, int plane, const cli_surf *mv,
                         const cli_surf *fx, double *out, double T[16], double *rms, double stage[2],
                         int placement, cli_place_result *pres, int turn, int given)
{
    gmmreg_result r;
    size_t i;
    double t_lin = cli_now();
    if (stage) stage[0] = stage[1] = 0;
    for (i = 0; i < 16; i++) T[i] = (i % 5 == 0) ? 1.0 : 0.0;
    *rms = NAN;
    if (method == M_ICP) {
        gmmreg_icp_params ip;
        gmmreg_icp_info ii;
        double *nrm = NULL;
        double cm[3] = {0, 0, 0}, cf[3] = {0, 0, 0};
        memset(&ip, 0, sizeof ip);
        /* Start from the centroid offset: ICP from the identity is hopeless for far sets. */
        for (i = 0; i < mv->nv; i++) { cm[0] += mv->v[3 * i]; cm[1] += mv->v[3 * i + 1]; cm[2] += mv->v[3 * i + 2]; }
        for (i = 0; i < fx->nv; i++) { cf[0] += fx->v[3 * i]; cf[1] += fx->v[3 * i + 1]; cf[2] += fx->v[3 * i + 2]; }
        for (i = 0; i < 3; i++) T[4 * i + 3] = cf[i] / (double)fx->nv - cm[i] / (double)mv->nv;
        ip.init = T;
        if (plane) {
            nrm = (double *)malloc(sizeof(double) * 3 * fx->nv);
            if (!nrm) { fprintf(stderr, "ssm %s: out of memory\n", cmd); return -1; }
            gmmreg_mesh_vertex_normals(nrm, fx->v, fx->nv, fx->t, fx->nt);
            ip.point_to_plane = 1;
        }
        {
            double Tinit[16];
            memcpy(Tinit, T, sizeof Tinit);
            ip.init = Tinit;
            r = gmmreg_icp(T, mv->v, mv->nv, fx->v, fx->nv, nrm, &ip, &ii, NULL);
        }
        free(nrm);
        if (r != GMMREG_OK) { fprintf(stderr, "ssm %s: %s: icp: %s\n", cmd, name, gmmreg_result_string(r)); return -1; }
        *rms = ii.rms;
        cli_apply_affine(out, mv->v, mv->nv, T);
        return 0;
    }
    if (method == M_NAIVE || method == M_NICP) {
        /* the correspondence methods share gadsm's placement (place.c) */
        cli_place_result pr;
        char e[200];
        if (given && pres) pr = *pres;
        else if (cli_place(&pr, mv->v, mv->nv, fx->v, fx->nv, placement, e, sizeof e)) { fprintf(stderr, "ssm %s: %s: %s\n", cmd, name, e); return -1; }
        memcpy(T, pr.T, sizeof pr.T);
        if (turn) {
            /* curvature-guided turn (gmmreg_turn_search; the curvature from simplex_mesh.h): what
               positions alone cannot tell apart */
            double *hm = (double *)malloc(sizeof(double) * mv->nv), *hf = (double *)malloc(sizeof(double) * fx->nv);
            gmmreg_turn_params tp;
            gmmreg_turn_info ti;
            memset(&tp, 0, sizeof tp);
            if (hm && hf && cli_turn_params(&tp.range_deg, &tp.position_weight) == 0 &&
                smesh_mesh_curvature(hm, mv->v, mv->nv, mv->t, mv->nt, 5, NULL) == SMESH_OK &&
                smesh_mesh_curvature(hf, fx->v, fx->nv, fx->t, fx->nt, 10, NULL) == SMESH_OK &&
                gmmreg_turn_search(T, mv->v, hm, mv->nv, fx->v, hf, fx->nv, fx->t, fx->nt, &tp, &ti, NULL) == GMMREG_OK)
                pr.turn_deg = ti.turn_deg;
            free(hm); free(hf);
            memcpy(pr.T, T, sizeof pr.T);
            snprintf(pr.desc + strlen(pr.desc), sizeof pr.desc - strlen(pr.desc), "+turn");
        }
        if (pres) *pres = pr;
        cli_apply_affine(out, mv->v, mv->nv, T);
    } else {
        /* GMM-L2 on grid-stratified subsets of 1500 points per set (cli_grid_subsample; see
           cli.h for why more and stratified points). The nicp method places by
           similarity over 1, 0.5, 0.3, 0.2 like gadsm's default (see cmd_gadsm.c); the
           register models use 1, 0.5, 0.2, 0.1. */
        static const double scales[4] = {1.0, 0.5, 0.2, 0.1};
        gmmreg_gmm_params gp;
        gmmreg_gmm_info gi;
        size_t na, nb;
        double *ga = cli_grid_subset_points(mv->v, mv->nv, 1500, &na), *gb = cli_grid_subset_points(fx->v, fx->nv, 1500, &nb);
        memset(&gp, 0, sizeof gp);
        gp.model = method == M_GMM_RIGID ? GMMREG_RIGID : method == M_GMM_SIM ? GMMREG_SIMILARITY : GMMREG_AFFINE;
        if (!ga || !gb) { free(ga); free(gb); fprintf(stderr, "ssm %s: out of memory\n", cmd); return -1; }
        gp.dim = 3;
        gp.scales = scales; gp.nscales = 4;
        r = gmmreg_gmm(T, ga, na, gb, nb, &gp, &gi, NULL);
        free(ga); free(gb);
        if (r != GMMREG_OK) { fprintf(stderr, "ssm %s: %s: gmm: %s\n", cmd, name, gmmreg_result_string(r)); return -1; }
        cli_apply_affine(out, mv->v, mv->nv, T);
    }
    if (stage) { double t = cli_now(); stage[0] = t - t_lin; t_lin = t; }
    if (method == M_NAIVE) {
        /* The naive reference: similarity placement, then each vertex moved to its closest
           point on the target surface. */
        gmmreg_mesh_bvh bvh;
        double acc = 0;
        memset(&bvh, 0, sizeof bvh);
        if (gmmreg_mesh_bvh_build(&bvh, fx->v, fx->nv, fx->t, fx->nt, NULL) != GMMREG_OK) { fprintf(stderr, "ssm %s: out of memory\n", cmd); return -1; }
        for (i = 0; i < mv->nv; i++) {
            gmmreg_closest c;
            gmmreg_mesh_closest(&bvh, out + 3 * i, &c);
            acc += c.dist2;
            out[3 * i] = c.point[0]; out[3 * i + 1] = c.point[1]; out[3 * i + 2] = c.point[2];
        }
        gmmreg_mesh_bvh_free(&bvh);
        *rms = sqrt(acc / (double)mv->nv);
    }
    if (method == M_NICP) {
        gmmreg_nicp_params np;
        gmmreg_nicp_info ni;
        memset(&np, 0, sizeof np);
        r = gmmreg_nicp(out, out, mv->nv, mv->t, mv->nt, fx->v, fx->nv, fx->t, fx->nt, &np, &ni, NULL);
        if (r != GMMREG_OK) { fprintf(stderr, "ssm %s: %s: nicp: %s\n", cmd, name, gmmreg_result_string(r)); return -1; }
        *rms = ni.rms;
    }
    if (stage) stage[1] = cli_now() - t_lin;
    return 0;
}

static int parse_method(const char *s, int allow_linear)
{
    if (allow_linear) {
        if (!strcmp(s, "gmm-rigid")) return M_GMM_RIGID;
        if (!strcmp(s, "gmm-similarity")) return M_GMM_SIM;
        if (!strcmp(s, "gmm-affine")) return M_GMM_AFFINE;
        if (!strcmp(s, "icp")) return M_ICP;
    }
    if (!strcmp(s, "nicp")) return M_NICP;
    if (!strcmp(s, "naive")) return M_NAIVE;
    return -1;
}

int cmd_register(int argc, char **argv)
{
    const char *out = NULL, *files[2] = {NULL, NULL};
    int a, nf = 0, method = -1, plane = 0, rc = CLI_EFAIL, i;
    cli_surf mv, fx;
    double T[16], rms, *moved = NULL;
    memset(&mv, 0, sizeof mv);
    memset(&fx, 0, sizeof fx);
    for (a = 0; a < argc; a++) {
        if (!strcmp(argv[a], "--quiet")) continue;
        else if (!strcmp(argv[a], "--help")) goto usage;
        else if (!strcmp(argv[a], "--out") && a + 1 < argc) out = argv[++a];
        else if (!strcmp(argv[a], "--method") && a + 1 < argc) {
            method = parse_method(argv[++a], 1);
            if (method < 0) { fprintf(stderr, "ssm register: unknown --method %s\n", argv[a]); goto usage; }
        }
        else if (!strcmp(argv[a], "--point-to-plane")) plane = 1;
        else if (argv[a][0] == '-' && argv[a][1]) { fprintf(stderr, "ssm register: unknown or incomplete option %s\n", argv[a]); goto usage; }
        else if (nf < 2) files[nf++] = argv[a];
        else { fprintf(stderr, "ssm register: expects MOVING and FIXED only\n"); goto usage; }
    }
    if (method < 0 || !out || nf != 2) { fprintf(stderr, "ssm register: --method, --out, MOVING and FIXED are required\n"); goto usage; }
    if (sio_format_from_path(out) == SIO_AUTO) { fprintf(stderr, "ssm register: %s: unknown mesh extension\n", out); goto usage; }
    if (cli_load_surface("register", files[0], &mv) || cli_load_surface("register", files[1], &fx)) goto done;
    moved = (double *)malloc(sizeof(double) * 3 * mv.nv);
    if (!moved) { fprintf(stderr, "ssm register: out of memory\n"); goto done; }
    if (register_pair("register", files[0], method, plane, &mv, &fx, moved, T, &rms, NULL, CLI_PLACE_MULTI, NULL, 1, 0)) goto done;
    if (cli_write_surface("register", out, moved, mv.nv, mv.t, mv.nt)) goto done;
    printf("{\"moving\": "); cli_json_string(stdout, files[0]);
    printf(", \"fixed\": "); cli_json_string(stdout, files[1]);
    printf(", \"output\": "); cli_json_string(stdout, out);
    printf(", \"method\": \"%s\", \"transform\": [", method == M_GMM_RIGID ? "gmm-rigid" : method == M_GMM_SIM ? "gmm-similarity" :
           method == M_GMM_AFFINE ? "gmm-affine" : method == M_ICP ? "icp" : "nicp");
    for (i = 0; i < 4; i++)
        printf("%s[%.12g, %.12g, %.12g, %.12g]", i ? ", " : "", T[4 * i], T[4 * i + 1], T[4 * i + 2], T[4 * i + 3]);
    printf("]");
    if (method == M_NICP) printf(", \"transform_stage\": \"gmm-similarity before nicp\"");
    if (isfinite(rms)) printf(", \"rms\": %.10g", rms);
    printf("}\n");
    rc = CLI_OK;
    goto done;
usage:
    fprintf(stderr, "usage: ssm register --method gmm-rigid|gmm-similarity|gmm-affine|icp|nicp [--point-to-plane] --out MESH MOVING FIXED\n"
                    "       MOVING and FIXED: meshes or label volumes; prints the transform as JSON\n");
    rc = CLI_EUSAGE;
done:
    cli_surf_free(&mv); cli_surf_free(&fx); free(moved);
    return rc;
}

/* Mean distance of points to a surface (closest point on its triangles); NaN without memory. */
static double mean_surface_distance(const double *p, size_t n, const cli_surf *s)
{
    gmmreg_mesh_bvh bvh;
    double acc = 0;
    size_t i;
    memset(&bvh, 0, sizeof bvh);
    if (gmmreg_mesh_bvh_build(&bvh, s->v, s->nv, s->t, s->nt, NULL) != GMMREG_OK) return NAN;
    for (i = 0; i < n; i++) {
        gmmreg_closest c;
        gmmreg_mesh_closest(&bvh, p + 3 * i, &c);
        acc += sqrt(c.dist2);
    }
    gmmreg_mesh_bvh_free(&bvh);
    return acc / (double)n;
}

/* The template of nicp / naive: a label volume gives gadsm's coarsened template surface (about
   5000 triangles, genus 0 when grooming), so every method registers about the same number of
   points (the full-resolution surface of a femur has 83k vertices: 35 s per subject); a mesh
   is used as given. */
static int load_template(const char *path, const cli_corr_opts *co, cli_surf *t)
{
    if (cli_is_volume_path(path)) {
        cli_template_opts to;
        char e[512];
        memset(&to, 0, sizeof to);
        to.smooth = 10; to.target_faces = co->template_faces ? co->template_faces : 5000;
        to.groom = co->groom; to.genus0 = co->groom;
        if (cli_template_surface(path, &to, t, e, sizeof e)) { fprintf(stderr, "ssm correspond: %s: %s\n", path, e); return -1; }
        return 0;
    }
    return cli_load_surface_groomed("correspond", path, t, co->groom, co->groom);
}

/* Every readable subject registered onto T; with jobs > 1 in that many worker processes
   (subject k in worker k % jobs), each result passed back through DIR/.nicp_work/<k>.bin, so the
   outputs are the same bytes whatever the job count (registration is a pure function of
   template and subject). */
typedef struct reg_out { int ok, reflected; double sec, st[2], rms, md, chamfer[2], cx; cli_place_result pl; } reg_out;
static void register_one(char **argv, size_t k, int method, const cli_surf *T, const cli_surf *S, const cli_corr_opts *co,
                         double *x, reg_out *r)
{
    double t0 = cli_now(), Tm[16];
    cli_surf Sm;
    const cli_surf *use = S;
    int given = 0;
    memset(r, 0, sizeof *r);
    memset(&Sm, 0, sizeof Sm);
    if (co->reflect) {
        /* --reflect auto: the subject or its mirror image across the plane x = its centroid's x,
           whichever the placement fits better (place.c); --reflect FILE: as the list says */
        char e[200];
        size_t i;
        int m = co->reflect_list ? co->reflect_list[k] : 0;
        for (i = 0; i < S->nv; i++) r->cx += S->v[3 * i] / (double)S->nv;
        if (!co->reflect_list)
            m = cli_place_reflect(&r->pl, T->v, T->nv, S->v, S->nv, S->t, S->nt, r->cx, co->placement, r->chamfer, e, sizeof e);
        if (m < 0) { fprintf(stderr, "ssm correspond: %s: %s\n", argv[k], e); r->sec = cli_now() - t0; return; }
        if (m == 1) {
            Sm.nv = S->nv; Sm.nt = S->nt;
            Sm.v = (double *)malloc(sizeof(double) * 3 * S->nv); Sm.t = (uint32_t *)malloc(sizeof(uint32_t) * 3 * S->nt);
            if (!Sm.v || !Sm.t) { cli_surf_free(&Sm); fprintf(stderr, "ssm correspond: %s: out of memory\n", argv[k]); return; }
            memcpy(Sm.v, S->v, sizeof(double) * 3 * S->nv); memcpy(Sm.t, S->t, sizeof(uint32_t) * 3 * S->nt);
            cli_mirror_x(Sm.v, Sm.nv, Sm.t, Sm.nt, r->cx);
            use = &Sm; r->reflected = 1;
        }
        given = !co->reflect_list;   /* auto placed both already */
    }
    r->ok = register_pair("correspond", argv[k], method, 0, T, use, x, Tm, &r->rms, r->st, co->placement, &r->pl, !co->no_turn, given) == 0;
    r->sec = cli_now() - t0;
    if (r->ok) r->md = mean_surface_distance(x, T->nv, use);
    cli_surf_free(&Sm);
    cli_progress("  %s: %s%s, rms %.4g, %.2f s\n", argv[k], r->ok ? "ok" : "FAILED", r->ok && r->reflected ? " (mirrored)" : "", r->rms, r->sec);
}

typedef struct reg_ctx { char **argv; int method; const cli_surf *T, *subj; const cli_corr_opts *co; } reg_ctx;

/* one subject for cli_run_jobs: its reg_out, then (when ok) its 3 T->nv moved points */
static int register_job(size_t k, void *user, void **out, size_t *bytes)
{
    const reg_ctx *c = (const reg_ctx *)user;
    size_t pts = sizeof(double) * 3 * c->T->nv;
    unsigned char *buf = (unsigned char *)malloc(sizeof(reg_out) + pts);
    reg_out *r = (reg_out *)buf;
    *out = buf; *bytes = 0;
    if (!buf) return -1;
    register_one(c->argv, k, c->method, c->T, &c->subj[k], c->co, (double *)(buf + sizeof(reg_out)), r);
    *bytes = sizeof(reg_out) + (r->ok ? pts : 0);
    return r->ok ? 0 : 1;
}

static int register_all(char **argv, size_t K, int method, const cli_surf *T, const cli_surf *subj, const cli_corr_opts *co,
                        double *X, reg_out *R)
{
    size_t k, pts = sizeof(double) * 3 * T->nv;
    char work[4200];
    reg_ctx c;
    unsigned char *skip = (unsigned char *)calloc(K, 1);
    int *rc = (int *)calloc(K, sizeof *rc), res = -1;
    void **outs = (void **)calloc(K, sizeof *outs);
    size_t *bytes = (size_t *)calloc(K, sizeof *bytes);
    if (!skip || !rc || !outs || !bytes || cli_join(work, sizeof work, co->out, ".nicp_work", "")) goto done;
    for (k = 0; k < K; k++) skip[k] = !subj[k].v;
    c.argv = argv; c.method = method; c.T = T; c.subj = subj; c.co = co;
    if (cli_run_jobs(K, co->jobs > 1 ? co->jobs : 1, work, skip, register_job, &c, rc, outs, bytes)) goto done;
    for (k = 0; k < K; k++) {
        if (skip[k]) continue;
        memset(&R[k], 0, sizeof R[k]);
        if (bytes[k] < sizeof(reg_out)) continue;   /* the worker ended without a result */
        memcpy(&R[k], outs[k], sizeof R[k]);
        if (R[k].ok && bytes[k] == sizeof(reg_out) + pts) memcpy(X + 3 * T->nv * k, (unsigned char *)outs[k] + sizeof(reg_out), pts);
        else R[k].ok = 0;
    }
    res = 0;
done:
    for (k = 0; outs && k < K; k++) free(outs[k]);
    free(skip); free(rc); free(outs); free(bytes);
    return res;
}

/* The workers' results into the run's arrays; a subject the worker mirrored (--reflect) is
   mirrored here too (refl[k] toggles: the surface in memory is what the next pass, the rounds and
   the entropy steps see). */
static void take_results(size_t K, const reg_out *R, cli_surf *subj, int *ok, double *sec, double *st, double *rmsv, double *md,
                         cli_place_result *pl, char **errs, int *refl, double *rch, double *rcx)
{
    size_t k;
    for (k = 0; k < K; k++) {
        if (!subj[k].v) continue;
        if (refl && R[k].ok) {
            int s0 = refl[k];   /* 1: the surface this pass saw was already the mirror image */
            if (R[k].chamfer[0] > 0) { rch[2 * k] = R[k].chamfer[s0]; rch[2 * k + 1] = R[k].chamfer[1 - s0]; rcx[k] = R[k].cx; }
            if (R[k].reflected) { cli_mirror_x(subj[k].v, subj[k].nv, subj[k].t, subj[k].nt, R[k].cx); refl[k] ^= 1; }
        }
        ok[k] = R[k].ok; sec[k] += R[k].sec; st[2 * k] = R[k].st[0]; st[2 * k + 1] = R[k].st[1];
        rmsv[k] = R[k].rms; md[k] = R[k].md; pl[k] = R[k].pl;
        if (!ok[k]) { free(errs[k]); errs[k] = strdup("registration failed"); }
    }
}

/* What the steps of correspond_mesh share: the inputs and their surfaces, the template (and
   which input it came from), the corresponded vertices X, the per-subject results of the
   workers, and the groupwise figures for qc.json. */
typedef struct mesh_run {
    char **argv;
    size_t K, tk;
    int method, groom;
    const char *out, *tmpl_path, *fmt_ext;
    cli_surf tmpl, *subj;
    double *X, *sec, *st, *rmsv, *md;
    int *ok;
    char **errs;
    cli_place_result *pl;
    reg_out *R;
    cli_gw_info gwi;
    double gw_seconds, gw_template_move;
    int gw_rounds;
    int *refl;                /* --reflect: 1 when subject k is corresponded as its mirror image */
    int refl_list;            /* --reflect FILE: the choice was the list's (no placement fits) */
    double *rch, *rcx;        /* its placement fits as given and mirrored (2 per subject), mirror plane x */
} mesh_run;

/* Groupwise (a), co->groupwise rounds: the template becomes the Procrustes mean of the
   corresponded population and every subject is registered to it again. -1 after a message. */
static int mesh_template_rounds(mesh_run *M, const cli_corr_opts *co)
{
    size_t k;
    int round;
    for (round = 0; round < co->groupwise; round++) {
        /* groupwise (a): the template becomes the Procrustes mean of the corresponded population
           (in the template subject's frame, the template's connectivity) and every subject is
           registered to it again */
        double *mean = (double *)malloc(sizeof(double) * 3 * M->tmpl.nv), chg = 0;
        size_t okn = 0;
        size_t ref = M->tk;
        if (M->tmpl_path) for (ref = 0; ref < M->K && strcmp(M->argv[ref], M->tmpl_path); ref++) {}
        if (ref >= M->K || !M->ok[ref]) for (ref = 0; ref < M->K && !M->ok[ref]; ref++) {}
        if (ref >= M->K) { free(mean); fprintf(stderr, "ssm correspond: groupwise: no corresponded subject\n"); return -1; }
        {
            gmmreg_result gr = mean ? gmmreg_procrustes_mean(mean, M->X, M->K, M->tmpl.nv, M->ok, ref, NULL) : GMMREG_ERR_NOMEM;
            if (gr != GMMREG_OK) { free(mean); fprintf(stderr, "ssm correspond: groupwise: no mean: %s\n", gmmreg_result_string(gr)); return -1; }
        }
        for (k = 0; k < M->tmpl.nv * 3; k++) { double d = mean[k] - M->tmpl.v[k]; chg += d * d; }
        memcpy(M->tmpl.v, mean, sizeof(double) * 3 * M->tmpl.nv);
        free(mean);
        cli_progress("ssm correspond: groupwise round %d/%d: template moved %.3f mm RMS\n", round + 1, co->groupwise, sqrt(chg / (double)M->tmpl.nv));
        M->gw_rounds = round + 1; M->gw_template_move = sqrt(chg / (double)M->tmpl.nv);
        {   /* the rounds keep the pairwise pass's mirror choice (the surfaces in memory carry it) */
            cli_corr_opts cr = *co;
            cr.reflect = 0;
            if (register_all(M->argv, M->K, M->method, &M->tmpl, M->subj, &cr, M->X, M->R)) { fprintf(stderr, "ssm correspond: cannot start the workers\n"); return -1; }
        }
        take_results(M->K, M->R, M->subj, M->ok, M->sec, M->st, M->rmsv, M->md, M->pl, M->errs, NULL, NULL, NULL);
        for (k = 0; k < M->K; k++) okn += M->ok[k] != 0;
        (void)okn;
    }
    return 0;
}

/* Groupwise (b), co->entropy_steps > 0: the entropy step on the corresponded vertices. */
static int mesh_entropy(mesh_run *M, const cli_corr_opts *co)
{
    if (co->entropy_steps > 0) {
        uint32_t *as = NULL, *aj = NULL;
        char e[200];
        double t0 = cli_now();
        cli_gw_opts go;
        cli_gw_defaults(&go, co->entropy_steps);
        if (cli_adjacency_from_tris(M->tmpl.t, M->tmpl.nt, M->tmpl.nv, &as, &aj)) { fprintf(stderr, "ssm correspond: out of memory\n"); return -1; }
        cli_progress("ssm correspond: groupwise, %d steps\n", go.iterations);
        if (cli_groupwise(M->X, M->K, M->tmpl.nv, M->ok, M->subj, as, aj, &go, &M->gwi, e, sizeof e)) cli_progress("ssm correspond: groupwise skipped: %s\n", e);
        M->gw_seconds = cli_now() - t0;
        free(as); free(aj);
    }
    return 0;
}

/* The output meshes and qc.json (written to a .tmp and renamed); CLI_OK, or CLI_EFAIL when a
   subject failed or qc.json could not be written. */
static int mesh_write_outputs(mesh_run *M)
{
    size_t k;
    int failures = 0;
    FILE *qc;
    char path[4200], qctmp[4200], name[512], qcpath[4096];
    {
        const cli_surf *T = &M->tmpl;
        if (!(qc = cli_qc_open("correspond", M->out, qcpath, sizeof qcpath, qctmp, sizeof qctmp))) return CLI_EFAIL;
        fprintf(qc, "{\n  \"method\": \"%s\",\n  \"template\": ", M->method == M_NAIVE ? "naive" : "nicp");
        cli_json_string(qc, M->tmpl_path ? M->tmpl_path : M->argv[M->tk]);
        fprintf(qc, ",\n  \"groupwise\": {\"template_rounds\": %d, \"last_template_move_mm\": %.4g, \"entropy_steps\": %d, \"entropy_start\": %.6g, \"entropy_end\": %.6g, \"rms_move_mm\": %.4g, \"seconds_entropy\": %.3f}",
                M->gw_rounds, M->gw_template_move, M->gwi.iterations, M->gwi.entropy_start, M->gwi.entropy_end, M->gwi.rms_move_mm, M->gw_seconds);
        fprintf(qc, ",\n  \"template_vertices\": %lu,\n  \"grooming\": %s,\n  \"template_genus0\": %s,\n  \"subjects\": [\n",
                (unsigned long)T->nv, M->groom ? "[\"largest 6-connected component\", \"fill enclosed cavities\"]" : "[]",
                M->groom && cli_is_volume_path(M->tmpl_path ? M->tmpl_path : M->argv[M->tk]) ? "true" : "false");
        for (k = 0; k < M->K; k++) {
            cli_basename_noext(name, sizeof name, M->argv[k]);
            if (M->ok[k]) {
                if (cli_join(path, sizeof path, M->out, name, M->fmt_ext) ||
                    cli_write_surface("correspond", path, M->X + k * 3 * T->nv, T->nv, T->t, T->nt)) {
                    M->ok[k] = 0; free(M->errs[k]); M->errs[k] = strdup("could not write the output mesh");
                }
            }
            if (!M->ok[k]) failures++;
            fprintf(qc, "    {\"input\": "); cli_json_string(qc, M->argv[k]);
            fprintf(qc, ", \"name\": "); cli_json_string(qc, name);
            if (M->ok[k]) {
                fprintf(qc, ", \"output\": \"%s%s\", \"rms_mm\": %.6g, \"mean_distance_mm\": %.6g", name, M->fmt_ext, M->rmsv[k], M->md[k]);
                char pj[1024];
                cli_place_json(pj, sizeof pj, &M->pl[k]);
                fprintf(qc, ", \"placement\": \"%s\"%s", M->pl[k].desc, pj);
                if (M->refl) {
                    if (M->refl_list) fprintf(qc, ", \"reflected\": %s, \"reflection_source\": \"list\"", M->refl[k] ? "true" : "false");
                    else fprintf(qc, ", \"reflected\": %s, \"reflection_chamfer_mm\": [%.4g, %.4g]", M->refl[k] ? "true" : "false", M->rch[2 * k], M->rch[2 * k + 1]);
                    if (M->refl[k]) fprintf(qc, ", \"reflection_matrix\": [-1, 0, 0, %.9g, 0, 1, 0, 0, 0, 0, 1, 0]", 2.0 * M->rcx[k]);
                }
            }
            if (M->subj[k].v) {   /* topology of the (groomed) subject surface */
                smesh_topology tp;
                memset(&tp, 0, sizeof tp);
                if (smesh_mesh_topology(&tp, M->subj[k].t, M->subj[k].nt, M->subj[k].nv, NULL) == SMESH_OK)
                    fprintf(qc, ", \"surface_euler\": %ld, \"surface_genus\": %ld, \"surface_components\": %lu, \"surface_boundary_edges\": %lu",
                            tp.euler, tp.genus, (unsigned long)tp.n_components, (unsigned long)tp.n_boundary_edges);
            }
            fprintf(qc, ", \"seconds\": %.3f, \"seconds_register\": %.3f, \"seconds_%s\": %.3f, \"error\": ", M->sec[k], M->st[2 * k],
                    M->method == M_NAIVE ? "closest" : "nicp", M->st[2 * k + 1]);
            if (M->ok[k]) fprintf(qc, "null"); else cli_json_string(qc, M->errs[k] ? M->errs[k] : "failed");
            fprintf(qc, "}%s\n", k + 1 < M->K ? "," : "");
        }
        fprintf(qc, "  ],\n  \"failures\": %d\n}\n", failures);
        if (cli_qc_close("correspond", qc, qctmp, qcpath, failures, -1, M->K)) return CLI_EFAIL;
    }
    return failures ? CLI_EFAIL : CLI_OK;
}

/* ssm correspond --method nicp|naive: surfaces, template, pairwise passes (the second with the
   subject nearest the mean), groupwise rounds, entropy steps, outputs. */
static int correspond_mesh(int argc, char **argv, const cli_corr_opts *co, int method)
{
    mesh_run M;
    size_t K = (size_t)argc, k;
    int rc = CLI_EFAIL, pass, passes;
    memset(&M, 0, sizeof M);
    M.argv = argv; M.K = K; M.method = method; M.groom = co->groom;
    M.out = co->out; M.tmpl_path = co->tmpl; M.fmt_ext = co->ext;
    if (cli_mkdirs(M.out)) { fprintf(stderr, "ssm correspond: %s: cannot create directory\n", M.out); return CLI_EFAIL; }
    M.subj = (cli_surf *)calloc(M.K, sizeof *M.subj);
    M.ok = (int *)calloc(M.K, sizeof *M.ok);
    M.sec = (double *)calloc(M.K, sizeof *M.sec);
    M.st = (double *)calloc(2 * M.K, sizeof *M.st);
    M.rmsv = (double *)calloc(M.K, sizeof *M.rmsv);
    M.md = (double *)calloc(M.K, sizeof *M.md);
    M.errs = (char **)calloc(M.K, sizeof *M.errs);
    M.pl = (cli_place_result *)calloc(M.K, sizeof *M.pl);
    M.R = (reg_out *)calloc(M.K, sizeof *M.R);
    if (co->reflect) { M.refl_list = co->reflect_list != NULL; M.refl = (int *)calloc(M.K, sizeof *M.refl); M.rch = (double *)calloc(2 * M.K, sizeof *M.rch); M.rcx = (double *)calloc(M.K, sizeof *M.rcx); }
    if (!M.subj || !M.ok || !M.sec || !M.st || !M.rmsv || !M.md || !M.errs || !M.pl || !M.R || (co->reflect && (!M.refl || !M.rch || !M.rcx))) { fprintf(stderr, "ssm correspond: out of memory\n"); goto done; }
    for (k = 0; k < M.K; k++) {
        char why[256];
        M.ok[k] = cli_load_surface_groomed("correspond", M.argv[k], &M.subj[k], M.groom, 0) == 0;
        if (!M.ok[k]) M.errs[k] = strdup("could not read or extract a surface");
        else if (!co->allow_open && !cli_surf_closed(&M.subj[k], why, sizeof why)) {   /* was "ok" with genus -1 in qc.json */
            fprintf(stderr, "ssm correspond: %s: %s\n", M.argv[k], why);
            M.ok[k] = 0; M.errs[k] = strdup(why);
            cli_surf_free(&M.subj[k]);
        }
    }
    if (M.tmpl_path) {
        char why[256];
        if (load_template(M.tmpl_path, co, &M.tmpl)) goto done;
        if (!co->allow_open && !cli_surf_closed(&M.tmpl, why, sizeof why)) { fprintf(stderr, "ssm correspond: template %s: %s\n", M.tmpl_path, why); goto done; }
        passes = 1;
    } else {
        for (M.tk = 0; M.tk < M.K && !M.ok[M.tk]; M.tk++) {}
        if (M.tk == M.K) { fprintf(stderr, "ssm correspond: no readable input\n"); goto done; }
        passes = M.K > 2 ? 2 : 1;   /* pass 1 with the first subject, pass 2 with the one nearest the mean */
        if (co->template_out && passes == 1) { rc = cli_template_file_write(co->template_out, M.argv[M.tk], co->canon, M.K) ? CLI_EFAIL : CLI_OK; goto done; }
    }
    for (pass = 0; pass < passes; pass++) {
        const cli_surf *T;
        if (!M.tmpl_path) {   /* the chosen subject, made genus 0 when grooming */
            cli_surf_free(&M.tmpl);
            if (load_template(M.argv[M.tk], co, &M.tmpl)) goto done;
        }
        T = &M.tmpl;
        free(M.X);
        M.X = (double *)malloc(sizeof(double) * 3 * T->nv * M.K);
        if (!M.X) { fprintf(stderr, "ssm correspond: out of memory\n"); goto done; }
        cli_progress("ssm correspond: pass %d/%d, template %s (%lu vertices)\n", pass + 1, passes,
                     M.tmpl_path ? M.tmpl_path : M.argv[M.tk], (unsigned long)T->nv);
        memset(M.sec, 0, sizeof(double) * M.K);
        if (register_all(M.argv, M.K, M.method, T, M.subj, co, M.X, M.R)) { fprintf(stderr, "ssm correspond: cannot start the workers\n"); goto done; }
        take_results(M.K, M.R, M.subj, M.ok, M.sec, M.st, M.rmsv, M.md, M.pl, M.errs, M.refl, M.rch, M.rcx);
        if (pass + 1 < passes) {
            size_t nk = cli_nearest_to_mean(M.X, M.K, T->nv, M.ok);
            if (co->template_out) {   /* ssm template: the choice the second pass would make */
                rc = cli_template_file_write(co->template_out, M.argv[nk], co->canon, M.K) ? CLI_EFAIL : CLI_OK;
                goto done;
            }
            if (nk == M.tk) break;
            M.tk = nk;
        }
    }
    if (mesh_template_rounds(&M, co) || mesh_entropy(&M, co)) goto done;
    rc = mesh_write_outputs(&M);
done:
    for (k = 0; M.subj && k < K; k++) cli_surf_free(&M.subj[k]);
    for (k = 0; M.errs && k < K; k++) free(M.errs[k]);
    cli_surf_free(&M.tmpl);
    free(M.subj); free(M.ok); free(M.sec); free(M.st); free(M.rmsv); free(M.md); free(M.errs); free(M.X); free(M.pl); free(M.R);
    free(M.refl); free(M.rch); free(M.rcx);
    return rc;
}

/* The options that decide a run's outputs besides the template and the inputs (not --out,
   --jobs, --format, --quiet, --groupwise, --entropy-steps), in one fixed order: what a template
   file records and what ssm correspond --template FILE must match. */
static void corr_canon(char *buf, size_t n, const char *method, const cli_corr_opts *co)
{
    snprintf(buf, n, "method=%s groom=%d nicp=%d placement=%d evolve=%d turn_search=%d preset=%s search=%s alpha=%.17g beta=%.17g "
                     "allow_open=%d template_faces=%lu%s", method, co->groom, co->nicp, co->placement, -co->no_evolve, !co->no_turn,
             co->preset ? co->preset : "default", co->search ? co->search : "normal", co->alpha, co->beta, co->allow_open,
             (unsigned long)co->template_faces, co->reflect == 2 ? " reflect=list" : co->reflect ? " reflect=auto" : "");
}

/* --reflect FILE: the inputs to mirror, one per line (an input's path or its base name without
   extension; blank lines and lines starting with # skipped). Returns a calloc'd flag per input
   (1 = mirror), or NULL after saying why (unreadable file, a name no input has). */
static signed char *reflect_list_read(const char *path, char **files, size_t K)
{
    size_t n, k, line = 0;
    char *text = cli_read_text_file(path, &n), *p, *e;
    signed char *fl = (signed char *)calloc(K ? K : 1, 1);
    if (!text || !fl) {
        fprintf(stderr, "ssm correspond: --reflect %s: %s (expects none, auto or a file listing the inputs to mirror)\n", path, text ? "out of memory" : "cannot read");
        free(text); free(fl); return NULL;
    }
    for (p = text; p && *p; p = e) {
        char want[512];
        size_t hits = 0, l;
        e = strchr(p, '\n');
        if (e) *e++ = 0;
        line++;
        while (*p == ' ' || *p == '\t' || *p == '\r') p++;
        l = strlen(p);
        while (l && (p[l - 1] == ' ' || p[l - 1] == '\t' || p[l - 1] == '\r')) p[--l] = 0;
        if (!*p || *p == '#') continue;
        cli_basename_noext(want, sizeof want, p);
        for (k = 0; k < K; k++) {
            char have[512];
            cli_basename_noext(have, sizeof have, files[k]);
            if (!strcmp(have, want)) { fl[k] = 1; hits++; }
        }
        if (!hits) {
            fprintf(stderr, "ssm correspond: --reflect %s: line %lu: %s is not the name of any input\n", path, (unsigned long)line, p);
            free(text); free(fl); return NULL;
        }
    }
    free(text);
    return fl;
}

int cmd_correspond(int argc, char **argv) { return cli_correspond_run(argc, argv, NULL); }

int cli_correspond_run(int argc, char **argv, const char *template_out)
{
    char canon[512], tsrc[4096], tcanon[512];
    int tfile = 0;
    const char *out = NULL, *tmpl = NULL, *method = NULL, *fmt = "vtk", *preset = NULL, *search = NULL;
    size_t jobs = 1;
    double alpha = 0, beta = 0;
    int groom = 1, nicp = 1, placement = CLI_PLACE_MULTI, no_evolve = 0, no_turn = 0, allow_open = 0, reflect = 0;
    const char *reflect_file = NULL;
    signed char *rlist = NULL;
    size_t groupwise = (size_t)-1, entropy = 0;   /* groupwise: -1 = the method's default */
    cli_corr_opts co;
    char **files = (char **)calloc((size_t)argc + 1, sizeof(char *)), ext[16];
    int a, nf = 0, rc;
    if (!files) return CLI_EFAIL;
    for (a = 0; a < argc; a++) {
        if (!strcmp(argv[a], "--quiet")) continue;
        else if (!strcmp(argv[a], "--help")) goto usage;
        else if (!strcmp(argv[a], "--out") && a + 1 < argc) out = argv[++a];
        else if (template_out && (!strcmp(argv[a], "--template") || !strcmp(argv[a], "--format"))) {
            fprintf(stderr, "ssm template: %s: not an option of ssm template (it chooses the template and writes no mesh)\n", argv[a]);
            goto usage;
        }
        else if (!strcmp(argv[a], "--template") && a + 1 < argc) tmpl = argv[++a];
        else if (!strcmp(argv[a], "--method") && a + 1 < argc) method = argv[++a];
        else if (!strcmp(argv[a], "--format") && a + 1 < argc) fmt = argv[++a];
        else if (!strcmp(argv[a], "--preset") && a + 1 < argc) preset = argv[++a];
        else if (!strcmp(argv[a], "--search") && a + 1 < argc) search = argv[++a];
        else if (!strcmp(argv[a], "--alpha") && a + 1 < argc) { if (cli_parse_double("--alpha", argv[++a], &alpha)) goto usage; if (alpha <= 0) { fprintf(stderr, "ssm correspond: --alpha (the evolution's internal-force weight) must be positive, got %s\n", argv[a]); goto usage; } }
        else if (!strcmp(argv[a], "--beta") && a + 1 < argc) { if (cli_parse_double("--beta", argv[++a], &beta)) goto usage; if (beta <= 0) { fprintf(stderr, "ssm correspond: --beta (the evolution's external-force weight) must be positive, got %s\n", argv[a]); goto usage; } }
        else if (!strcmp(argv[a], "--allow-open")) allow_open = 1;
        else if (!strcmp(argv[a], "--no-groom")) groom = 0;
        else if (!strcmp(argv[a], "--no-nicp")) nicp = 0;
        else if (!strcmp(argv[a], "--no-evolve")) no_evolve = 1;
        else if (!strcmp(argv[a], "--evolve")) no_evolve = -1;
        else if (!strcmp(argv[a], "--no-turn-search")) no_turn = 1;
        else if (!strcmp(argv[a], "--reflect") && a + 1 < argc) {
            const char *rm = argv[++a];
            if (!strcmp(rm, "auto")) reflect = 1;
            else if (!strcmp(rm, "none")) reflect = 0;
            else { reflect = 2; reflect_file = rm; }   /* a list of the inputs to mirror */
        }
        else if (!strcmp(argv[a], "--groupwise") && a + 1 < argc) { if (cli_parse_size("--groupwise", argv[++a], &groupwise, 0, 100)) goto usage; }
        else if (!strcmp(argv[a], "--entropy-steps") && a + 1 < argc) { if (cli_parse_size("--entropy-steps", argv[++a], &entropy, 0, 1000)) goto usage; }
        else if (!strcmp(argv[a], "--placement") && a + 1 < argc) {
            const char *pm = argv[++a];
            if (!strcmp(pm, "multistart")) placement = CLI_PLACE_MULTI;
            else if (!strcmp(pm, "similarity")) placement = CLI_PLACE_SIMILARITY;
            else if (!strcmp(pm, "multistart-similarity")) placement = CLI_PLACE_MULTI_SIMILARITY;
            else { fprintf(stderr, "ssm correspond: --placement expects multistart|multistart-similarity|similarity\n"); goto usage; }
        }
        else if (!strcmp(argv[a], "--jobs") && a + 1 < argc) { if (cli_parse_size("--jobs", argv[++a], &jobs, 1, 256)) goto usage; }
        else if (argv[a][0] == '-' && argv[a][1]) { fprintf(stderr, "ssm correspond: unknown or incomplete option %s\n", argv[a]); goto usage; }
        else files[nf++] = argv[a];
    }
    if (!out || !method || nf < 1) { fprintf(stderr, "ssm %s: --method, --out and at least one INPUT are required\n", template_out ? "template" : "correspond"); goto usage; }
    if (cli_format_ext("correspond", fmt, ext, sizeof ext)) goto usage;
    if (reflect == 2 && !(rlist = reflect_list_read(reflect_file, files, (size_t)nf))) { free(files); free(rlist); return CLI_EUSAGE; }
    if (reflect == 1 && placement == CLI_PLACE_SIMILARITY) { fprintf(stderr, "ssm correspond: --reflect auto needs a multi-start placement (not --placement similarity)\n"); goto usage; }
    if (template_out && tmpl) { fprintf(stderr, "ssm template: --template: the template is what this command chooses; give none\n"); goto usage; }
    if (tmpl && cli_template_file_is(tmpl)) {
        /* a file of ssm template: its input, and its options must be these; every subject on its
           own (the all-at-once run it equals is the one with --groupwise 0) */
        if (cli_template_file_read(tmpl, tsrc, sizeof tsrc, tcanon, sizeof tcanon)) { free(files); free(rlist); return CLI_EFAIL; }
        if ((groupwise != (size_t)-1 && groupwise > 0) || entropy > 0) {
            fprintf(stderr, "ssm correspond: --template %s (from ssm template) corresponds each subject on its own; --groupwise and "
                            "--entropy-steps depend on the whole population and are refused with it\n", tmpl);
            goto usage;
        }
        groupwise = 0;
        tfile = 1;
    }
    memset(&co, 0, sizeof co);
    co.out = out; co.tmpl = tmpl; co.ext = ext; co.jobs = jobs; co.preset = preset; co.search = search;
    co.alpha = alpha; co.beta = beta; co.groom = groom; co.nicp = nicp; co.placement = placement; co.no_evolve = no_evolve; co.no_turn = no_turn; co.groupwise = groupwise == (size_t)-1 ? (!strcmp(method, "gadsm") ? 1 : 0) : (int)groupwise; co.entropy_steps = (int)entropy; co.allow_open = allow_open; co.reflect = reflect; co.reflect_list = rlist;
    corr_canon(canon, sizeof canon, method, &co);
    co.canon = canon; co.template_out = template_out;
    if (tfile) {
        if (strcmp(canon, tcanon)) {
            fprintf(stderr, "ssm correspond: --template %s was chosen with other options; its outputs would not be the all-at-once run's.\n"
                            "  template file: %s\n  this run:      %s\n", tmpl, tcanon, canon);
            free(files); free(rlist);
            return CLI_EUSAGE;
        }
        co.tmpl = tsrc;
    }
    if (template_out && strcmp(method, "nicp") && strcmp(method, "naive") && strcmp(method, "gadsm")) {
        fprintf(stderr, "ssm template: --method %s: ssm template chooses templates for gadsm, nicp and naive\n", method);
        goto usage;
    }
    if (!strcmp(method, "nicp")) rc = correspond_mesh(nf, files, &co, M_NICP);
    else if (!strcmp(method, "naive")) rc = correspond_mesh(nf, files, &co, M_NAIVE);
    else if (!strcmp(method, "gadsm")) rc = cmd_correspond_gadsm(nf, files, &co);
    else { fprintf(stderr, "ssm correspond: unknown --method %s (gadsm, nicp, naive)\n", method); goto usage; }
    free(files); free(rlist);
    return rc;
usage:
    if (template_out) {
        fprintf(stderr, "usage: ssm template --method gadsm|nicp|naive [--placement multistart|multistart-similarity|similarity] [--no-turn-search]\n"
                        "                    [--reflect none|auto|FILE] [--no-groom] [--preset default|paper] [--search normal|window] [--alpha A] [--beta B] [--no-nicp]\n"
                        "                    [--evolve|--no-evolve] [--allow-open] [--groupwise N] [--entropy-steps N] [--jobs N] --out T INPUT...\n"
                        "       the input the all-at-once `ssm correspond` would take as template (the subject nearest the mean\n"
                        "       after a first pass with the first input), written to the text file T with its method and options\n"
                        "       (correspond's; the groupwise ones do not change the choice); `ssm correspond --template T` with the\n"
                        "       same method and options then gives, for ONE_INPUT, the bytes the all-at-once run gives for it when\n"
                        "       that run has no groupwise round (gadsm's default round re-estimates the template from everyone)\n");
        free(files); free(rlist);
        return CLI_EUSAGE;
    }
    fprintf(stderr, "usage: ssm correspond --method gadsm|nicp|naive [--template VOLUME|MESH|T] [--format vtk|ply|...] [--jobs N] --out DIR INPUT...\n"
                    "       --template T (a file of ssm template): each subject on its own against T's input, with T's options;\n"
                    "              the mesh equals the all-at-once run's with --groupwise 0 (--groupwise/--entropy-steps refused)\n"
                    "       (--method demons|uniform|spharm: ssm help correspond --method demons, and so on)\n"
                    "       every method: [--placement multistart|multistart-similarity|similarity] [--no-turn-search]\n"
                    "                     [--groupwise N] (template re-estimation rounds) [--entropy-steps N] [--no-groom]\n"
                    "                     [--reflect none|auto|FILE] (auto: each subject or its mirror image, the better placed;\n"
                    "                     FILE: the inputs to mirror, one name or path per line; for populations of left and\n"
                    "                     right organs; a mirrored output lies on the mirror image)\n"
                    "       gadsm: [--preset default|paper] [--search normal|window] [--alpha A] [--beta B] [--no-nicp] [--evolve|--no-evolve]\n"
                    "              INPUT label volumes\n"
                    "              grooming by default: largest component + cavities filled; genus-0 template\n"
                    "       nicp, naive (similarity + closest point): INPUT meshes or label volumes, closed manifolds\n"
                    "              ([--allow-open]: open or non-manifold subject and template surfaces taken as they are)\n"
                    "       writes DIR/<name>.vtk (one connectivity for all) and DIR/qc.json\n");
    free(files); free(rlist);
    return CLI_EUSAGE;
}
