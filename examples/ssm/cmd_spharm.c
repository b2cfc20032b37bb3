/* ssm correspond --method spharm: the SPHARM-PDM-style baseline (issue 17; Brechbuehler et al.
   1995, Styner et al. 2006). Every subject on its own: surface (label volumes groomed and made
   genus 0 by simplex_mesh.h through cli_load_surface_groomed; meshes as given, genus != 0
   refused), conformal map + area correction, real spherical harmonics up to --degree, the
   parameter turned by the first-order ellipsoid, the expansion resampled on an icosphere of
   --level: point i of every output is the same parameter point, i.e. the correspondence.
   The axis signs the ellipsoid leaves open are resolved against a flip template (SPHARM-PDM's
   --flipTemplate): --template, else the first readable input. One mesh per input (the
   icosphere's connectivity, in the subject's frame) and qc.json. sph_demons.h does the work. */
#define _POSIX_C_SOURCE 200809L
#include "cli.h"
#include "jobs.h"
#include "shape_io.h"
#include "sph_demons.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

typedef struct sp_opts {
    const char *out, *tmpl, *ext;
    int groom, no_area, no_align, no_flip, tmpl_rot;
    size_t degree, level, jobs;
} sp_opts;

typedef struct sp_result {
    int ok;
    double seconds;
    sphd_spharm_info info;
    char err[240];
} sp_result;   /* followed by 3 n doubles when ok */

typedef struct sp_ctx {
    const sp_opts *o;
    const cli_surf *subj;
    char **argv;
    const sphd_real *flip;        /* the flip template's points (object frame), NULL = none */
    size_t n;                     /* points per output */
} sp_ctx;

static void sp_params(sphd_spharm_params *p, const sp_opts *o)
{
    memset(p, 0, sizeof *p);
    p->degree = (unsigned)o->degree;
    p->level = (unsigned)o->level;
    p->no_area_correction = o->no_area;
    p->no_align = o->no_align;
}

static void sp_error(char *buf, size_t n, sphd_result r, const sphd_spharm_info *in, const cli_surf *s, const sp_opts *o)
{
    char d[200];
    if (r == SPHD_ERR_TOPOLOGY || (r == SPHD_ERR_DEGENERATE && in->map.topo.degenerate))
        snprintf(buf, n, "spherical parameterisation: %s (SPHARM needs a closed genus-0 surface)",
                 sphd_topology_describe(&in->map.topo, d, sizeof d));
    else if (r == SPHD_ERR_TOO_FEW)
        snprintf(buf, n, "degree %lu needs at least %lu surface vertices, the surface has %lu",
                 (unsigned long)o->degree, (unsigned long)sphd_sh_count((unsigned)o->degree), (unsigned long)s->nv);
    else if (r == SPHD_ERR_NOCONVERGE)
        snprintf(buf, n, "spherical parameterisation: %lu triangles stay inverted on the sphere", (unsigned long)in->map.flipped);
    else snprintf(buf, n, "spharm: %s", sphd_result_string(r));
}

static int sp_subject(size_t k, void *user, void **out, size_t *bytes)
{
    const sp_ctx *c = (const sp_ctx *)user;
    const cli_surf *s = &c->subj[k];
    size_t sz = sizeof(sp_result) + sizeof(double) * 3 * c->n;
    unsigned char *buf = (unsigned char *)calloc(1, sz);
    sp_result *res = (sp_result *)buf;
    sphd_spharm_params p;
    sphd_result r;
    double t0 = cli_now();
    *out = NULL; *bytes = 0;
    if (!buf) return -1;
    *out = buf; *bytes = sizeof(sp_result);
    sp_params(&p, c->o);
    p.flip_template = c->flip;
    p.template_rotation = c->o->tmpl_rot;
    r = sphd_spharm((double *)(buf + sizeof(sp_result)), &res->info, s->v, s->nv, s->t, s->nt, &p, NULL);
    if (r != SPHD_OK) { sp_error(res->err, sizeof res->err, r, &res->info, s, c->o); return -1; }
    res->ok = 1;
    res->seconds = cli_now() - t0;
    *bytes = sz;
    cli_progress("  %s: ok, %.2f s (area distortion %.2f -> %.3f, fit rms %.3f mm)\n", c->argv[k],
                 res->seconds, res->info.area.area_log_mean_before, res->info.area.area_log_mean, res->info.fit.rms);
    return 0;
}

/* The flip template's points in its ellipsoid frame (third-moment signs only). */
static int sp_template(const sp_opts *o, const char *path, const cli_surf *given, sphd_real *pts, char *err, size_t en)
{
    cli_surf own;
    const cli_surf *s = given;
    sphd_spharm_params p;
    sphd_spharm_info info;
    sphd_result r;
    memset(&own, 0, sizeof own);
    if (!s) {
        if (cli_load_surface_groomed("correspond", path, &own, o->groom, o->groom)) { snprintf(err, en, "could not read or extract a surface"); return -1; }
        s = &own;
    }
    sp_params(&p, o);
    p.object_frame = o->tmpl_rot != 2;   /* --align pose compares in the input frame */
    r = sphd_spharm(pts, &info, s->v, s->nv, s->t, s->nt, &p, NULL);
    if (r != SPHD_OK) sp_error(err, en, r, &info, s, o);
    cli_surf_free(&own);
    return r == SPHD_OK ? 0 : -1;
}

static void sp_json_doubles(FILE *f, const char *key, const double *v, size_t n)
{
    size_t i;
    fprintf(f, ", \"%s\": [", key);
    for (i = 0; i < n; i++) fprintf(f, "%s%.5g", i ? ", " : "", v[i]);
    fprintf(f, "]");
}

static void sp_write_qc(FILE *qc, const sp_opts *o, const char *tmpl, size_t n, size_t nt, char **argv, size_t K,
                        const sp_result *const *res, const cli_surf *subj, const double *load_s, const char *const *errs,
                        const cli_qc *q, const char *const *flags, int failures, size_t flagged)
{
    size_t k;
    fprintf(qc, "{\n  \"method\": \"spharm\",\n  \"template\": ");
    cli_json_string(qc, tmpl ? tmpl : "");   /* the flip template (bench and build read "template") */
    fprintf(qc, ",\n  \"template_role\": \"%s\",\n", o->no_flip ? "none (third-moment signs only)" :
            "flip template: each subject keeps the proper sign choice of its ellipsoid axes closest to it");
    fprintf(qc, "  \"degree\": %lu,\n  \"level\": %lu,\n  \"points\": %lu,\n  \"triangles\": %lu,\n",
            (unsigned long)o->degree, (unsigned long)o->level, (unsigned long)n, (unsigned long)nt);
    fprintf(qc, "  \"parameterisation\": \"%s\",\n  \"alignment\": \"%s\",\n",
            o->no_area ? "conformal (FLASH + Moebius balancing), no area correction" :
            "conformal (FLASH + Moebius balancing), then area correction by Moser steps",
            o->no_align ? "none" : o->tmpl_rot == 2 ? "first-order ellipsoid, then the parameter rotation that fits the template best after translation and scale (the poses compared, --align pose)" : o->tmpl_rot ? "first-order ellipsoid, then the parameter rotation that fits the template best after a similarity (SHREC-style, --align template)" :
            "first-order ellipsoid: pole on the major axis, zero meridian on the middle axis");
    fprintf(qc, "  \"grooming\": %s,\n  \"subjects\": [\n",
            o->groom ? "[\"label volumes: largest 6-connected component\", \"fill enclosed cavities\", \"genus 0 (simplex_mesh.h)\"]" : "[]");
    for (k = 0; k < K; k++) {
        char name[512];
        const sp_result *d = res[k];
        cli_basename_noext(name, sizeof name, argv[k]);
        fprintf(qc, "    {\"input\": "); cli_json_string(qc, argv[k]);
        fprintf(qc, ", \"name\": "); cli_json_string(qc, name);
        fprintf(qc, ", \"input_kind\": \"%s\"", cli_is_volume_path(argv[k]) ? (o->groom ? "label volume, groomed, genus 0" : "label volume") : "mesh");
        if (subj[k].v) fprintf(qc, ", \"surface_vertices\": %lu, \"surface_triangles\": %lu", (unsigned long)subj[k].nv, (unsigned long)subj[k].nt);
        if (d && d->info.map.topo.nt)
            fprintf(qc, ", \"surface_euler\": %ld, \"surface_genus\": %ld, \"surface_components\": %lu",
                    d->info.map.topo.euler, d->info.map.topo.genus, (unsigned long)d->info.map.topo.components);
        if (d && d->ok) {
            const sphd_spharm_info *in = &d->info;
            fprintf(qc, ", \"output\": \"%s%s\"", name, o->ext);
            fprintf(qc, ", \"conformal_angle_mean_deg\": %.4g, \"conformal_area_log_mean\": %.4g", in->map.angle_mean_deg, in->map.area_log_mean);
            fprintf(qc, ", \"area_log_mean\": %.4g, \"area_log_max\": %.4g, \"angle_mean_deg\": %.4g, \"area_steps\": %u, \"sphere_flipped\": %lu",
                    in->area.area_log_mean, in->area.area_log_max, in->area.angle_mean_deg, in->area.iters, (unsigned long)in->area.flipped);
            fprintf(qc, ", \"fit_rms_mm\": %.4g, \"fit_max_mm\": %.4g", in->fit.rms, in->fit.max);
            sp_json_doubles(qc, "ellipsoid_semi_axes_mm", in->ellipsoid.semi_axes, 3);
            sp_json_doubles(qc, "ellipsoid_center_mm", in->ellipsoid.center, 3);
            sp_json_doubles(qc, "ellipsoid_skew", in->ellipsoid.skew, 3);
            if (!o->no_flip && !o->no_align) {
                fprintf(qc, ", \"flip\": %d", in->flip);
                if (o->tmpl_rot) fprintf(qc, ", \"template_rms_mm\": %.4g, \"template_turn_deg\": %.4g", in->template_rms, in->template_turn_deg);
                else sp_json_doubles(qc, "flip_rms_mm", in->flip_rms, 4);
            }
            if (q[k].valid)
                fprintf(qc, ", \"mean_distance_mm\": %.4g, \"written_p95_distance_mm\": %.4g, \"written_max_distance_mm\": %.4g, \"written_flipped_faces\": %lu, \"written_degenerate_faces\": %lu",
                        q[k].mean_mm, q[k].p95_mm, q[k].max_mm, (unsigned long)q[k].flipped, (unsigned long)q[k].degenerate);
            fprintf(qc, ", \"seconds_surface\": %.3f, \"seconds_spharm\": %.3f, \"seconds\": %.3f", load_s[k], d->seconds, load_s[k] + d->seconds);
        }
        fprintf(qc, ", \"flags\": "); cli_json_string(qc, flags[k] ? flags[k] : "");
        fprintf(qc, ", \"error\": ");
        if (d && d->ok) fprintf(qc, "null"); else cli_json_string(qc, errs[k] ? errs[k] : "failed");
        fprintf(qc, "}%s\n", k + 1 < K ? "," : "");
    }
    fprintf(qc, "  ],\n  \"failures\": %d,\n  \"flagged\": %lu\n}\n", failures, (unsigned long)flagged);
}

/* Outputs, QC against each subject's surface, flags. */
static size_t sp_outputs(const sp_opts *o, char **argv, size_t K, const double *X, size_t n, const sphd_mesh *ico,
                         const cli_surf *subj, const sp_result *const *res, int *ok, char **errs, char **flags, cli_qc *q)
{
    size_t k, flagged = 0;
    char path[4200];
    for (k = 0; k < K; k++) {
        char name[512], fl[400];
        size_t used;
        if (!ok[k]) continue;
        cli_basename_noext(name, sizeof name, argv[k]);
        if (cli_join(path, sizeof path, o->out, name, o->ext) ||
            cli_write_surface("correspond", path, X + 3 * n * k, n, ico->tris, ico->nt)) {
            ok[k] = 0; free(errs[k]); errs[k] = strdup("could not write the output mesh");
            continue;
        }
        cli_qc_mesh(X + 3 * n * k, n, ico->tris, ico->nt, &subj[k], &q[k]);
        cli_qc_flags(&q[k], 0, 0, res[k]->info.map.topo.genus, res[k]->info.map.topo.components, 0, fl, sizeof fl);
        used = strlen(fl);
        if (res[k]->info.area.area_log_mean > 0.5 && used + 60 < sizeof fl)
            snprintf(fl + used, sizeof fl - used, "%sarea distortion left %.2f (mean |log area ratio|)", used ? "; " : "",
                     res[k]->info.area.area_log_mean);
        if (fl[0]) { flags[k] = strdup(fl); flagged++; }
    }
    return flagged;
}

static int sp_run(size_t K, char **argv, const sp_opts *o)
{
    cli_subjects S;
    int mem = cli_subjects_init(&S, K), rc = CLI_EFAIL, failures = 0;
    cli_surf *subj = S.subj;
    sp_result **res = (sp_result **)calloc(K ? K : 1, sizeof *res);
    char **errs = S.errs, **flags = S.flags;
    int *rcs = S.rcs, *ok = S.ok;
    void **outs = S.outs;
    size_t *bytes = S.bytes, k, n = 0, nt = 0, tk = K, flagged;
    unsigned char *skip = S.skip;
    double *load_s = (double *)calloc(K ? K : 1, sizeof *load_s), *X = NULL;
    cli_qc *q = S.q;
    sphd_real *flip = NULL;
    sphd_mesh ico;
    const char *tmpl = o->tmpl;
    char err[300], work[4200], qcpath[4200], qctmp[4300];
    FILE *qc = NULL;
    sp_ctx c;
    memset(&ico, 0, sizeof ico);
    if (mem || !res || !load_s) { fprintf(stderr, "ssm correspond: out of memory\n"); goto done; }
    if (sphd_icosphere(&ico, (unsigned)o->level, NULL) != SPHD_OK) { fprintf(stderr, "ssm correspond: out of memory\n"); goto done; }
    n = ico.nv; nt = ico.nt;
    if (cli_mkdirs(o->out)) { fprintf(stderr, "ssm correspond: %s: cannot create directory\n", o->out); goto done; }
    cli_subjects_load(&S, argv, o->groom, load_s);
    for (k = 0; k < K; k++) {
        if (!skip[k] && tk == K && !o->tmpl) tk = k;
        if (o->tmpl && tk == K && !skip[k] && !strcmp(argv[k], o->tmpl)) tk = k;
    }
    if (!o->tmpl && tk == K) { fprintf(stderr, "ssm correspond: no readable input\n"); goto done; }
    if (!o->tmpl) tmpl = argv[tk];
    if (!o->no_flip && !o->no_align) {
        flip = (sphd_real *)malloc(sizeof(sphd_real) * 3 * n);
        if (!flip) { fprintf(stderr, "ssm correspond: out of memory\n"); goto done; }
        if (sp_template(o, tmpl, tk < K ? &subj[tk] : NULL, flip, err, sizeof err)) {
            fprintf(stderr, "ssm correspond: flip template %s: %s\n", tmpl, err);
            goto done;
        }
    }
    cli_progress("ssm correspond: spharm, degree %lu, icosphere level %lu (%lu points), flip template %s\n",
                 (unsigned long)o->degree, (unsigned long)o->level, (unsigned long)n, flip ? tmpl : "none");
    if (cli_join(work, sizeof work, o->out, ".spharm_work", "")) { fprintf(stderr, "ssm correspond: %s: path too long\n", o->out); goto done; }
    c.o = o; c.subj = subj; c.argv = argv; c.flip = flip; c.n = n;
    if (cli_run_jobs(K, o->jobs, work, skip, sp_subject, &c, rcs, outs, bytes)) { fprintf(stderr, "ssm correspond: cannot start the workers\n"); goto done; }
    X = (double *)calloc(3 * n * K, sizeof(double));
    if (!X) { fprintf(stderr, "ssm correspond: out of memory\n"); goto done; }
    for (k = 0; k < K; k++) {
        res[k] = bytes[k] >= sizeof(sp_result) ? (sp_result *)outs[k] : NULL;
        ok[k] = res[k] && res[k]->ok && bytes[k] == sizeof(sp_result) + sizeof(double) * 3 * n;
        if (ok[k]) memcpy(X + 3 * n * k, (const unsigned char *)outs[k] + sizeof(sp_result), sizeof(double) * 3 * n);
        if (!skip[k]) { free(errs[k]); errs[k] = ok[k] ? NULL : strdup(res[k] && res[k]->err[0] ? res[k]->err : "the worker ended without a result"); }
    }
    flagged = sp_outputs(o, argv, K, X, n, &ico, subj, (const sp_result *const *)res, ok, errs, flags, q);
    for (k = 0; k < K; k++) if (!ok[k]) failures++;
    if (!(qc = cli_qc_open("correspond", o->out, qcpath, sizeof qcpath, qctmp, sizeof qctmp))) goto done;
    sp_write_qc(qc, o, tmpl, n, nt, argv, K, (const sp_result *const *)res, subj, load_s, (const char *const *)errs, q,
                (const char *const *)flags, failures, flagged);
    for (k = 0; k < K; k++)
        if (!ok[k]) fprintf(stderr, "ssm correspond: %s: %s\n", argv[k], errs[k] ? errs[k] : "failed");
    {
        int qrc = cli_qc_close("correspond", qc, qctmp, qcpath, failures, (long)flagged, K);
        qc = NULL;
        if (qrc) goto done;
    }
    rc = failures ? CLI_EFAIL : CLI_OK;
done:
    if (qc) { fclose(qc); remove(qctmp); }
    cli_subjects_free(&S);
    sphd_mesh_free(&ico);
    free(res); free(load_s); free(X); free(flip);
    return rc;
}

static void sp_usage(void)
{
    fprintf(stderr, "usage: ssm correspond --method spharm [--degree L] [--level S] [--template VOLUME|MESH] [--no-flip-template]\n"
                    "                      [--align ellipsoid|template|pose] [--no-area-correction] [--no-align] [--format vtk|ply|...]\n"
                    "                      [--jobs N] [--no-groom]\n"
                    "                      --out DIR INPUT...\n"
                    "       SPHARM-PDM-style baseline: each surface mapped to the sphere (conformal, then area-corrected),\n"
                    "       x, y, z expanded in real spherical harmonics up to degree L (default 12) by least squares, the\n"
                    "       parameter turned by the first-order ellipsoid (pole on the major axis), and the expansion\n"
                    "       resampled on an icosphere of level S (default 4 = 2562 points; 3 = 642, 5 = 10242): point i of\n"
                    "       every output corresponds. Axis signs: the proper choice closest to the flip template (--template,\n"
                    "       else the first input); --no-flip-template uses the surface's third moments alone. --align template:\n"
                    "       after the ellipsoid, the parameter rotation fitting the template best after a similarity (SHREC-\n"
                    "       style; not in SPHARM-PDM); --align pose: the same with translation and scale only, so the\n"
                    "       subjects' poses decide between near-symmetric choices (inputs in one frame, within ~45 deg).\n"
                    "       INPUT: closed genus-0 meshes or label volumes (groomed, made genus 0); other topologies are\n"
                    "       refused. Writes DIR/<name>.vtk (the icosphere's connectivity) and DIR/qc.json.\n");
}

int cmd_correspond_spharm(int argc, char **argv, int *handled)
{
    sp_opts o;
    cli_corr_common cc;
    char **files, ext[16];
    int a, nf = 0, rc = CLI_EUSAGE, got;
    static const char *const mine[] = {"spharm", NULL};
    if (!(*handled = cli_method_is(argc, argv, mine))) return 0;
    memset(&o, 0, sizeof o);
    memset(&cc, 0, sizeof cc);
    cc.groom = 1; cc.jobs = 1; o.degree = 12; o.level = 4;
    files = (char **)calloc((size_t)argc + 1, sizeof(char *));
    if (!files) { fprintf(stderr, "ssm correspond: out of memory\n"); return CLI_EFAIL; }
    for (a = 0; a < argc; a++) {
        if ((got = cli_corr_option(argc, argv, &a, &cc)) < 0) goto usage;
        else if (got) continue;
        else if (!strcmp(argv[a], "--help")) { sp_usage(); free(files); return CLI_OK; }
        else if (!strcmp(argv[a], "--method") && a + 1 < argc) a++;
        else if (!strcmp(argv[a], "--no-area-correction")) o.no_area = 1;
        else if (!strcmp(argv[a], "--no-align")) o.no_align = 1;
        else if (!strcmp(argv[a], "--no-flip-template")) o.no_flip = 1;
        else if (!strcmp(argv[a], "--align") && a + 1 < argc) {
            a++;
            if (!strcmp(argv[a], "template")) o.tmpl_rot = 1;
            else if (!strcmp(argv[a], "pose")) o.tmpl_rot = 2;
            else if (strcmp(argv[a], "ellipsoid")) { fprintf(stderr, "ssm correspond: --align ellipsoid|template|pose, not %s\n", argv[a]); goto usage; }
        }
        else if (!strcmp(argv[a], "--degree") && a + 1 < argc) { if (cli_parse_size("--degree", argv[++a], &o.degree, 1, SPHD_SH_MAX_DEGREE)) goto usage; }
        else if (!strcmp(argv[a], "--level") && a + 1 < argc) { if (cli_parse_size("--level", argv[++a], &o.level, 1, 7)) goto usage; }
        else if (argv[a][0] == '-' && argv[a][1]) { fprintf(stderr, "ssm correspond: option %s is unknown, incomplete or not for --method spharm\n", argv[a]); goto usage; }
        else files[nf++] = argv[a];
    }
    if (cli_corr_options_done(&cc, nf, ext, sizeof ext)) goto usage;
    o.out = cc.out; o.tmpl = cc.tmpl; o.groom = cc.groom; o.jobs = cc.jobs; o.ext = ext;
    rc = sp_run((size_t)nf, files, &o);
    free(files);
    return rc;
usage:
    sp_usage();
    free(files);
    return CLI_EUSAGE;
}
