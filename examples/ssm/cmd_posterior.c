/* ssm posterior | complete: posterior shape models from a few observed points (ssm_pca.h's
   ssm_posterior; Albrecht, Luthi et al. 2013) and the reconstruction of a whole shape from a
   partial one, with its per-vertex predictive standard deviation. */
#define _POSIX_C_SOURCE 200809L   /* stat */
#include "cli.h"
#include "shape_io.h"
#include "ssm_pca.h"
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#define NEED_ARG(opt) do { if (a + 1 >= argc) { fprintf(stderr, "ssm %s: %s needs a value\n", cmd, opt); goto usage; } } while (0)

/* Observations: index, xyz in the subject's frame, sd (mm). */
typedef struct obs_set { size_t n; size_t *idx; double *xyz, *sd; } obs_set;

static void obs_free(obs_set *o) { free(o->idx); free(o->xyz); free(o->sd); memset(o, 0, sizeof *o); }

#define OBS_MAX_BYTES ((size_t)1 << 30)   /* a text file of 1 GiB holds ~20M observations */

/* One number token from *p (no further than end); 0 when there is none or it is malformed. */
static int obs_number(const char **p, const char *end, double *v)
{
    char tok[64]; size_t k = 0; char *e;
    while (*p < end && (**p == ' ' || **p == '\t' || **p == '\r')) (*p)++;
    while (*p < end && **p != ' ' && **p != '\t' && **p != '\r' && **p != '\n' && k + 1 < sizeof tok) tok[k++] = *(*p)++;
    if (k == 0 || k + 1 >= sizeof tok) return 0;
    tok[k] = 0;
    errno = 0;
    *v = strtod(tok, &e);
    return *e == 0 && errno != ERANGE;
}

/* Parses `vertex_index x y z [sd_mm]` lines ('#' starts a comment, blank lines skipped) from
   memory. N = the model's point count; default_sd for lines without their own. 0, or -1 with a
   message naming the line in err. Refuses: a malformed line, an index >= N, a duplicate index,
   NaN or infinite values, a negative sd, no observation at all. */
static int obs_parse(const char *buf, size_t n, size_t N, double default_sd, obs_set *o, char *err, size_t en)
{
    const char *p = buf, *end = buf + n;
    size_t cap = 0, line = 0, j;
    unsigned char *seen = (unsigned char *)calloc(N ? N : 1, 1);
    memset(o, 0, sizeof *o);
    if (!seen) { snprintf(err, en, "out of memory"); return -1; }
    while (p < end) {
        const char *eol = (const char *)memchr(p, '\n', (size_t)(end - p)), *q;
        double v[5]; int k = 0; size_t id;
        if (!eol) eol = end;
        line++;
        for (q = p; q < eol && (*q == ' ' || *q == '\t' || *q == '\r'); q++) {}
        if (q == eol || *q == '#') { p = eol + (eol < end); continue; }
        for (q = p; q < eol; q++) if (*q == '#' || *q == 0) break;
        {
            const char *c = p, *ce = q;
            while (k < 5) {
                while (c < ce && (*c == ' ' || *c == '\t' || *c == '\r')) c++;
                if (c >= ce) break;
                if (!obs_number(&c, ce, &v[k])) { snprintf(err, en, "line %lu: not a number", (unsigned long)line); goto fail; }
                k++;
            }
            while (c < ce && (*c == ' ' || *c == '\t' || *c == '\r')) c++;
            if (c < ce) { snprintf(err, en, "line %lu: more than 5 values (vertex_index x y z [sd_mm])", (unsigned long)line); goto fail; }
        }
        if (k < 4) { snprintf(err, en, "line %lu: expected vertex_index x y z [sd_mm], got %d value%s", (unsigned long)line, k, k == 1 ? "" : "s"); goto fail; }
        if (!(v[0] >= 0) || v[0] != floor(v[0]) || v[0] >= 9.0e15) { snprintf(err, en, "line %lu: vertex index %.17g is not a non-negative integer", (unsigned long)line, v[0]); goto fail; }
        id = (size_t)v[0];
        if (id >= N) { snprintf(err, en, "line %lu: vertex index %lu out of range (the model has %lu points)", (unsigned long)line, (unsigned long)id, (unsigned long)N); goto fail; }
        for (j = 1; j < (size_t)k; j++)
            if (!isfinite(v[j])) { snprintf(err, en, "line %lu: NaN or infinite value", (unsigned long)line); goto fail; }
        if (k == 5 && v[4] < 0) { snprintf(err, en, "line %lu: negative sd %g", (unsigned long)line, v[4]); goto fail; }
        if (seen[id]) { snprintf(err, en, "line %lu: vertex %lu observed twice (give each vertex once)", (unsigned long)line, (unsigned long)id); goto fail; }
        seen[id] = 1;
        if (o->n == cap) {
            size_t nc = cap ? 2 * cap : 64;
            size_t *ni = (size_t *)realloc(o->idx, nc * sizeof *ni);
            double *nx, *ns;
            if (ni) o->idx = ni;
            nx = ni ? (double *)realloc(o->xyz, 3 * nc * sizeof *nx) : NULL;
            if (nx) o->xyz = nx;
            ns = nx ? (double *)realloc(o->sd, nc * sizeof *ns) : NULL;
            if (!ns) { snprintf(err, en, "out of memory"); goto fail; }
            o->sd = ns; cap = nc;
        }
        o->idx[o->n] = id;
        o->xyz[3 * o->n] = v[1]; o->xyz[3 * o->n + 1] = v[2]; o->xyz[3 * o->n + 2] = v[3];
        o->sd[o->n] = k == 5 ? v[4] : default_sd;
        o->n++;
        p = eol + (eol < end);
    }
    free(seen);
    if (o->n == 0) { snprintf(err, en, "no observations (lines: vertex_index x y z [sd_mm])"); obs_free(o); return -1; }
    return 0;
fail:
    free(seen);
    obs_free(o);
    return -1;
}

static int obs_read(const char *cmd, const char *path, size_t N, double default_sd, obs_set *o)
{
    FILE *f = fopen(path, "rb");
    char *buf = NULL, err[256];
    size_t n = 0, cap = 0;
    int r;
    if (!f) { fprintf(stderr, "ssm %s: %s: %s\n", cmd, path, strerror(errno)); return -1; }
    for (;;) {
        size_t got;
        if (n == cap) {
            char *nb;
            if (cap >= OBS_MAX_BYTES) { fprintf(stderr, "ssm %s: %s: larger than 1 GiB\n", cmd, path); free(buf); fclose(f); return -1; }
            cap = cap ? 2 * cap : 65536;
            nb = (char *)realloc(buf, cap);
            if (!nb) { fprintf(stderr, "ssm %s: %s: out of memory\n", cmd, path); free(buf); fclose(f); return -1; }
            buf = nb;
        }
        got = fread(buf + n, 1, cap - n, f);
        n += got;
        if (got == 0) break;
    }
    if (ferror(f)) { fprintf(stderr, "ssm %s: %s: read error\n", cmd, path); free(buf); fclose(f); return -1; }
    fclose(f);
    r = obs_parse(buf ? buf : "", n, N, default_sd, o, err, sizeof err);
    free(buf);
    if (r) fprintf(stderr, "ssm %s: %s: %s\n", cmd, path, err);
    return r;
}

/* -1 with a message when out names the same file as one of the inputs (path or inode) */
static int same_as_input(const char *cmd, const char *out, const char *const *in, size_t nin)
{
    struct stat so, si;
    size_t i;
    int have = stat(out, &so) == 0;
    for (i = 0; i < nin; i++) {
        if (!in[i]) continue;
        if (!strcmp(out, in[i]) || (have && stat(in[i], &si) == 0 && si.st_dev == so.st_dev && si.st_ino == so.st_ino)) {
            fprintf(stderr, "ssm %s: --out %s is the input %s; choose another output\n", cmd, out, in[i]);
            return -1;
        }
    }
    return 0;
}

static int parse_pose(const char *cmd, const char *s, int *pose)
{
    if (!strcmp(s, "similarity")) *pose = SSM_ALIGN_SIMILARITY;
    else if (!strcmp(s, "rigid")) *pose = SSM_ALIGN_RIGID;
    else if (!strcmp(s, "translation")) *pose = SSM_ALIGN_TRANSLATION;
    else if (!strcmp(s, "none")) *pose = SSM_ALIGN_NONE;
    else { fprintf(stderr, "ssm %s: --pose expects similarity|rigid|translation|none, got '%s'\n", cmd, s); return -1; }
    return 0;
}

typedef struct post_opts {
    const char *model, *observe, *out, *like;
    double sd, noise; int pose, json, frame_model;
} post_opts;

/* Shared part: model + observations -> posterior model (prior frame), pose, residual. */
static int run_posterior(const char *cmd, const post_opts *po, ssm_model *m, ssm_model *post, ssm_transform *T,
                         obs_set *o, double *noise2)
{
    ssm_posterior_params pp;
    ssm_result r;
    double prior_tr = 0.0, post_tr = 0.0, rms = 0.0;
    size_t j, k;
    r = ssm_model_load_file(m, po->model, NULL);
    if (r != SSM_OK) { fprintf(stderr, "ssm %s: %s: %s\n", cmd, po->model, ssm_result_string(r)); return -1; }
    if (obs_read(cmd, po->observe, m->n_points, po->sd, o)) return -1;
    memset(&pp, 0, sizeof pp);
    pp.pose = po->pose;
    *noise2 = 0.0;
    if (po->noise < 0) {   /* auto: the model's PPCA sigma^2 (mean discarded variance) */
        double s2 = 0.0;
        if (ssm_ppca_sigma2(m, m->n_modes, &s2) == SSM_OK) *noise2 = s2;
    } else *noise2 = po->noise * po->noise;
    /* *noise2 is in model units; the observations' units are s times those, so a first pass
       without it gives the pose scale s */
    r = SSM_OK;
    pp.noise2 = *noise2;
    if (*noise2 > 0.0 && po->pose != SSM_ALIGN_NONE && po->pose != SSM_ALIGN_TRANSLATION) {
        pp.noise2 = 0.0;
        r = ssm_posterior(m, post, T, o->idx, o->xyz, o->sd, o->n, &pp, NULL);
        ssm_model_free(post);
        pp.noise2 = *noise2 * T->s * T->s;
    }
    if (r == SSM_OK || r == SSM_ERR_NOCONVERGE) r = ssm_posterior(m, post, T, o->idx, o->xyz, o->sd, o->n, &pp, NULL);
    if (r == SSM_ERR_TOO_FEW) {
        fprintf(stderr, "ssm %s: %s: %lu observation%s: a %s pose needs at least 3 (or --pose translation|none)\n", cmd,
                po->observe, (unsigned long)o->n, o->n == 1 ? "" : "s", po->pose == SSM_ALIGN_RIGID ? "rigid" : "similarity");
        return -1;
    }
    if (r == SSM_ERR_DEGENERATE) {
        fprintf(stderr, "ssm %s: %s: the observed model points are coincident or collinear for the pose: %s\n", cmd, po->observe, ssm_result_string(r));
        return -1;
    }
    if (r == SSM_ERR_NOCONVERGE) cli_progress("ssm %s: warning: pose estimation stopped after 100 alternations (result kept)\n", cmd);
    else if (r != SSM_OK) { fprintf(stderr, "ssm %s: %s: %s\n", cmd, po->observe, ssm_result_string(r)); return -1; }
    for (j = 0; j < m->n_modes; j++) prior_tr += m->variances[j];
    for (j = 0; j < post->n_modes; j++) post_tr += post->variances[j];
    for (j = 0; j < o->n; j++) {   /* posterior mean at the observed points, in the subject's frame */
        double pnt[3];
        ssm_transform_apply(T, pnt, post->mean + 3 * o->idx[j], 1);
        for (k = 0; k < 3; k++) rms += (pnt[k] - o->xyz[3 * j + k]) * (pnt[k] - o->xyz[3 * j + k]);
    }
    rms = sqrt(rms / (double)o->n);
    if (po->json) {
        printf("{\"observations\": %lu, \"modes\": %lu, \"pose\": {\"scale\": %.10g, \"rotation\": [", (unsigned long)o->n,
               (unsigned long)post->n_modes, T->s);
        for (k = 0; k < 9; k++) printf("%s%.10g", k ? ", " : "", T->R[k]);
        printf("], \"translation\": [%.10g, %.10g, %.10g]}, \"rms_mm\": %.10g, \"variance_prior\": %.10g, "
               "\"variance_posterior\": %.10g, \"model_noise_sd_mm\": %.10g}\n", T->t[0], T->t[1], T->t[2], rms, prior_tr * T->s * T->s,
               post_tr * T->s * T->s, sqrt(*noise2) * T->s);
    } else {
        printf("%lu observations, %lu modes; pose scale %.6g, translation %.6g %.6g %.6g\n", (unsigned long)o->n,
               (unsigned long)post->n_modes, T->s, T->t[0], T->t[1], T->t[2]);
        printf("posterior mean at the observations: RMS %.4g mm; variance left %.4g of the prior's (%.4g -> %.4g mm^2);"
               " model noise sd %.4g mm\n", rms, prior_tr > 0 ? post_tr / prior_tr : 0.0, prior_tr * T->s * T->s,
               post_tr * T->s * T->s, sqrt(*noise2) * T->s);
    }
    return 0;
}

static int parse_common(const char *cmd, int argc, char **argv, post_opts *po, int complete)
{
    int a;
    memset(po, 0, sizeof *po);
    po->sd = 1.0; po->noise = -1.0;
    for (a = 0; a < argc; a++) {
        if (!strcmp(argv[a], "--quiet")) continue;
        else if (!strcmp(argv[a], "--model")) { NEED_ARG("--model"); po->model = argv[++a]; }
        else if (!strcmp(argv[a], "--observe")) { NEED_ARG("--observe"); po->observe = argv[++a]; }
        else if (!strcmp(argv[a], "--out")) { NEED_ARG("--out"); po->out = argv[++a]; }
        else if (complete && !strcmp(argv[a], "--like")) { NEED_ARG("--like"); po->like = argv[++a]; }
        else if (!strcmp(argv[a], "--sd")) {
            NEED_ARG("--sd");
            if (cli_parse_double("--sd", argv[++a], &po->sd)) goto usage;
            if (!(po->sd >= 0) || !isfinite(po->sd)) { fprintf(stderr, "ssm %s: --sd must be >= 0 mm\n", cmd); goto usage; }
        }
        else if (!strcmp(argv[a], "--model-noise")) {
            NEED_ARG("--model-noise");
            if (!strcmp(argv[++a], "ppca")) po->noise = -1.0;
            else if (cli_parse_double("--model-noise", argv[a], &po->noise)) goto usage;
            else if (!(po->noise >= 0) || !isfinite(po->noise)) { fprintf(stderr, "ssm %s: --model-noise must be ppca or an sd >= 0 mm\n", cmd); goto usage; }
        }
        else if (!strcmp(argv[a], "--pose")) { NEED_ARG("--pose"); if (parse_pose(cmd, argv[++a], &po->pose)) goto usage; }
        else if (!complete && !strcmp(argv[a], "--frame")) {
            NEED_ARG("--frame");
            a++;
            if (!strcmp(argv[a], "model")) po->frame_model = 1;
            else if (!strcmp(argv[a], "subject")) po->frame_model = 0;
            else { fprintf(stderr, "ssm %s: --frame expects subject|model, got '%s'\n", cmd, argv[a]); goto usage; }
        }
        else if (!strcmp(argv[a], "--json")) po->json = 1;
        else if (!strcmp(argv[a], "--help")) goto usage;
        else { fprintf(stderr, "ssm %s: unexpected argument %s\n", cmd, argv[a]); goto usage; }
    }
    if (!po->model || !po->observe || !po->out) { fprintf(stderr, "ssm %s: --model, --observe and --out are required\n", cmd); goto usage; }
    {
        const char *in[3];
        in[0] = po->model; in[1] = po->observe; in[2] = po->like;
        if (same_as_input(cmd, po->out, in, 3)) return CLI_EFAIL;
    }
    return 0;
usage:
    if (complete)
        fprintf(stderr, "usage: ssm complete --model MODEL --observe FILE [--like MESH] [--sd MM] [--model-noise ppca|MM] [--pose similarity|rigid|translation|none] [--json] --out MESH.vtk\n"
                        "  the whole shape from observed points: the posterior mean in the subject's frame, with its\n"
                        "  per-vertex predictive sd (mm) as the point scalar 'predictive_sd_mm'. FILE: one observation\n"
                        "  a line, 'vertex_index x y z [sd_mm]' in the subject's frame ('#' comments); --sd: the sd of\n"
                        "  lines without one (default 1 mm, 0 = exact); --model-noise: the model's own error added to\n"
                        "  every observation and to the predictive sd (default ppca: the mean discarded variance,\n"
                        "  Tipping & Bishop); --like: triangles from a mesh of the model.\n");
    else
        fprintf(stderr, "usage: ssm posterior --model MODEL --observe FILE [--sd MM] [--model-noise ppca|MM] [--pose similarity|rigid|translation|none] [--frame subject|model] [--json] --out MODEL2\n"
                        "  the posterior shape model given observed points (FILE as for ssm complete); saved in the\n"
                        "  subject's frame (the estimated pose applied), or with --frame model in the model's.\n");
    return CLI_EUSAGE;
}

int cmd_posterior(int argc, char **argv)
{
    const char *cmd = "posterior";
    post_opts po;
    ssm_model m, post;
    ssm_transform T;
    obs_set o;
    ssm_result r;
    double noise2 = 0.0;
    int rc = parse_common(cmd, argc, argv, &po, 0);
    if (rc) return rc;
    memset(&m, 0, sizeof m); memset(&post, 0, sizeof post); memset(&o, 0, sizeof o);
    rc = CLI_EFAIL;
    if (run_posterior(cmd, &po, &m, &post, &T, &o, &noise2)) goto done;
    if (!po.frame_model && (r = ssm_model_transform(&post, &T)) != SSM_OK) { fprintf(stderr, "ssm %s: %s\n", cmd, ssm_result_string(r)); goto done; }
    r = ssm_model_save_file(&post, po.out);
    if (r != SSM_OK) { fprintf(stderr, "ssm %s: %s: %s\n", cmd, po.out, ssm_result_string(r)); goto done; }
    if (!po.json) printf("wrote %s (%s frame)\n", po.out, po.frame_model ? "model" : "subject");
    rc = CLI_OK;
done:
    ssm_model_free(&m); ssm_model_free(&post); obs_free(&o);
    return rc;
}

int cmd_complete(int argc, char **argv)
{
    const char *cmd = "complete";
    post_opts po;
    ssm_model m, post;
    ssm_transform T;
    obs_set o;
    ssm_result r;
    sio_mesh like, out;
    sio_error e;
    double *sd = NULL, *shape = NULL, mx = 0.0, noise2 = 0.0;
    size_t i, N;
    int rc = parse_common(cmd, argc, argv, &po, 1);
    if (rc) return rc;
    memset(&m, 0, sizeof m); memset(&post, 0, sizeof post); memset(&o, 0, sizeof o); memset(&like, 0, sizeof like);
    rc = CLI_EFAIL;
    if (sio_format_from_path(po.out) != SIO_VTK) {
        fprintf(stderr, "ssm %s: --out %s: the per-vertex sd needs a VTK file (.vtk)\n", cmd, po.out);
        return CLI_EUSAGE;
    }
    if (run_posterior(cmd, &po, &m, &post, &T, &o, &noise2)) goto done;
    N = m.n_points;
    if (po.like) {
        memset(&e, 0, sizeof e);
        if (sio_read_mesh_file(&like, po.like, &e) != SIO_OK) { fprintf(stderr, "ssm %s: %s: %s\n", cmd, po.like, e.msg); goto done; }
        if (like.nv != N) {
            fprintf(stderr, "ssm %s: %s: has %lu points, the model %lu\n", cmd, po.like, (unsigned long)like.nv, (unsigned long)N);
            goto done;
        }
    }
    sd = (double *)malloc(N * sizeof *sd);
    shape = (double *)malloc(3 * N * sizeof *shape);
    if (!sd || !shape) { fprintf(stderr, "ssm %s: out of memory\n", cmd); goto done; }
    r = ssm_model_point_sd(&post, sd, post.n_modes, noise2);   /* shape uncertainty + the model's own error */
    if (r != SSM_OK) { fprintf(stderr, "ssm %s: %s\n", cmd, ssm_result_string(r)); goto done; }
    for (i = 0; i < N; i++) { sd[i] *= T.s; if (sd[i] > mx) mx = sd[i]; }   /* mm in the subject's frame */
    ssm_transform_apply(&T, shape, post.mean, N);
    memset(&out, 0, sizeof out);
    out.nv = N; out.v = shape; out.scalars = sd;
    snprintf(out.scalars_name, sizeof out.scalars_name, "predictive_sd_mm");
    if (po.like) { out.nt = like.nt; out.t = like.t; }
    memset(&e, 0, sizeof e);
    if (sio_write_mesh_file(po.out, &out, SIO_VTK, &e) != SIO_OK) { fprintf(stderr, "ssm %s: %s: %s\n", cmd, po.out, e.msg); goto done; }
    if (!po.json) printf("wrote %s (%lu vertices, predictive sd up to %.4g mm)\n", po.out, (unsigned long)N, mx);
    rc = CLI_OK;
done:
    ssm_model_free(&m); ssm_model_free(&post); obs_free(&o); sio_mesh_free(&like);
    free(sd); free(shape);
    return rc;
}
