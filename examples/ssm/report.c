/* The report of `ssm build`: model and evaluation of each method's corresponded meshes
   (ssm_pca.h), mean and +-3 sd meshes with per-vertex variance (VTK), their pictures (raster.c),
   metrics.json and a self-contained report.html (inline SVG plots, PNG data URIs, no script, no
   network). Also the small JSON reader the build uses for qc.json. */
#include "report.h"
#include "cli.h"
#include "ssm_pca.h"
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

/* ---------------------------------------------------------------- JSON reader */
typedef struct rj__p { const char *s, *e; int depth; } rj__p;

static void rj__ws(rj__p *p) { while (p->s < p->e && (*p->s == ' ' || *p->s == '\t' || *p->s == '\n' || *p->s == '\r')) p->s++; }

static int rj__value(rj__p *p, rj_val *v);

static int rj__string(rj__p *p, char **out)
{
    const char *q = ++p->s;   /* after the quote */
    size_t n = 0;
    char *s;
    while (q < p->e && *q != '"') { if (*q == '\\') q++; q++; n++; }
    if (q >= p->e) return -1;
    s = (char *)malloc(n * 3 + 1);   /* \uXXXX expands to at most 3 UTF-8 bytes */
    if (!s) return -1;
    n = 0;
    while (p->s < q) {
        char c = *p->s++;
        if (c == '\\') {
            c = *p->s++;
            switch (c) {
            case 'n': s[n++] = '\n'; break;
            case 't': s[n++] = '\t'; break;
            case 'r': s[n++] = '\r'; break;
            case 'b': s[n++] = '\b'; break;
            case 'f': s[n++] = '\f'; break;
            case 'u': {
                unsigned u = 0; int k;
                for (k = 0; k < 4 && p->s < q; k++) {
                    char h = *p->s++;
                    u = u * 16 + (unsigned)(h >= '0' && h <= '9' ? h - '0' : h >= 'a' && h <= 'f' ? h - 'a' + 10 : h >= 'A' && h <= 'F' ? h - 'A' + 10 : 0);
                }
                if (u < 0x80) s[n++] = (char)u;
                else if (u < 0x800) { s[n++] = (char)(0xC0 | (u >> 6)); s[n++] = (char)(0x80 | (u & 63)); }
                else { s[n++] = (char)(0xE0 | (u >> 12)); s[n++] = (char)(0x80 | ((u >> 6) & 63)); s[n++] = (char)(0x80 | (u & 63)); }
                break;
            }
            default: s[n++] = c;
            }
        } else {
            s[n++] = c;
        }
    }
    s[n] = 0;
    p->s = q + 1;
    *out = s;
    return 0;
}

static int rj__push(rj_val *v, int with_key)
{
    size_t cap = 4;
    while (cap < v->n + 1) cap *= 2;
    if (v->n == 0 || (v->n & (v->n - 1)) == 0 || v->n < 4) {   /* grow at powers of two */
        rj_val *k = (rj_val *)realloc(v->kids, cap * sizeof *k);
        if (!k) return -1;
        v->kids = k;
        if (with_key) {
            char **ks = (char **)realloc(v->keys, cap * sizeof *ks);
            if (!ks) return -1;
            v->keys = ks;
        }
    }
    memset(&v->kids[v->n], 0, sizeof v->kids[0]);
    if (with_key) v->keys[v->n] = NULL;
    return 0;
}

static int rj__container(rj__p *p, rj_val *v, int obj)
{
    char close = obj ? '}' : ']';
    v->type = obj ? RJ_OBJ : RJ_ARR;
    p->s++;
    rj__ws(p);
    if (p->s < p->e && *p->s == close) { p->s++; return 0; }
    for (;;) {
        if (rj__push(v, obj)) return -1;
        v->n++;
        rj__ws(p);
        if (obj) {
            if (p->s >= p->e || *p->s != '"' || rj__string(p, &v->keys[v->n - 1])) return -1;
            rj__ws(p);
            if (p->s >= p->e || *p->s != ':') return -1;
            p->s++;
        }
        if (rj__value(p, &v->kids[v->n - 1])) return -1;
        rj__ws(p);
        if (p->s < p->e && *p->s == ',') { p->s++; continue; }
        if (p->s < p->e && *p->s == close) { p->s++; return 0; }
        return -1;
    }
}

static int rj__value(rj__p *p, rj_val *v)
{
    const char *start;
    int r = 0;
    rj__ws(p);
    if (p->s >= p->e || ++p->depth > 64) return -1;
    start = p->s;
    if (*p->s == '{') r = rj__container(p, v, 1);
    else if (*p->s == '[') r = rj__container(p, v, 0);
    else if (*p->s == '"') { v->type = RJ_STR; r = rj__string(p, &v->str); }
    else if (p->e - p->s >= 4 && !strncmp(p->s, "true", 4)) { v->type = RJ_BOOL; v->num = 1; p->s += 4; }
    else if (p->e - p->s >= 5 && !strncmp(p->s, "false", 5)) { v->type = RJ_BOOL; v->num = 0; p->s += 5; }
    else if (p->e - p->s >= 4 && !strncmp(p->s, "null", 4)) { v->type = RJ_NULL; p->s += 4; }
    else {
        char buf[64], *end;
        size_t k = 0;
        while (p->s + k < p->e && k < sizeof buf - 1 && strchr("+-0123456789.eE", p->s[k])) { buf[k] = p->s[k]; k++; }
        buf[k] = 0;
        if (!k) return -1;
        v->type = RJ_NUM; v->num = strtod(buf, &end);
        if (end != buf + k) return -1;
        p->s += k;
    }
    p->depth--;
    v->src = start; v->src_len = (size_t)(p->s - start);
    return r;
}

int rj_parse(rj_val *v, const char *text, size_t n)
{
    rj__p p;
    memset(v, 0, sizeof *v);
    p.s = text; p.e = text + n; p.depth = 0;
    if (rj__value(&p, v)) { rj_free(v); return -1; }
    return 0;
}

void rj_free(rj_val *v)
{
    size_t i;
    for (i = 0; i < v->n; i++) {
        rj_free(&v->kids[i]);
        if (v->keys) free(v->keys[i]);
    }
    free(v->kids); free(v->keys); free(v->str);
    memset(v, 0, sizeof *v);
}

const rj_val *rj_get(const rj_val *o, const char *key)
{
    size_t i;
    if (!o || o->type != RJ_OBJ) return NULL;
    for (i = 0; i < o->n; i++) if (o->keys[i] && !strcmp(o->keys[i], key)) return &o->kids[i];
    return NULL;
}

double rj_num(const rj_val *v, double dflt) { return v && (v->type == RJ_NUM || v->type == RJ_BOOL) ? v->num : dflt; }
const char *rj_str(const rj_val *v) { return v && v->type == RJ_STR ? v->str : NULL; }

/* ---------------------------------------------------------------- meshes */
/* ASCII VTK polydata with na per-vertex arrays (names[i], arrays[i]) */
static int rep__write_vtk_n(const char *path, const double *v, size_t nv, const uint32_t *t, size_t nt, size_t na,
                            const char *const *names, const double *const *arrays)
{
    char tmp[4200];
    FILE *f;
    size_t i, a;
    int ok;
    snprintf(tmp, sizeof tmp, "%s.tmp", path);
    f = fopen(tmp, "w");
    if (!f) return -1;
    fprintf(f, "# vtk DataFile Version 3.0\nshapekit ssm build\nASCII\nDATASET POLYDATA\nPOINTS %lu double\n", (unsigned long)nv);
    for (i = 0; i < nv; i++) fprintf(f, "%.9g %.9g %.9g\n", v[3 * i], v[3 * i + 1], v[3 * i + 2]);
    fprintf(f, "POLYGONS %lu %lu\n", (unsigned long)nt, (unsigned long)(4 * nt));
    for (i = 0; i < nt; i++) fprintf(f, "3 %u %u %u\n", t[3 * i], t[3 * i + 1], t[3 * i + 2]);
    for (a = 0; a < na; a++) {
        if (a == 0) fprintf(f, "POINT_DATA %lu\n", (unsigned long)nv);
        fprintf(f, "SCALARS %s double 1\nLOOKUP_TABLE default\n", names[a]);
        for (i = 0; i < nv; i++) fprintf(f, "%.9g\n", arrays[a][i]);
    }
    ok = !ferror(f);
    if (fclose(f) != 0) ok = 0;
    if (!ok || rename(tmp, path) != 0) { remove(tmp); return -1; }
    return 0;
}

int rep_write_vtk(const char *path, const double *v, size_t nv, const uint32_t *t, size_t nt, const char *name,
                  const double *scalar)
{
    const char *names[1];
    const double *arrays[1];
    names[0] = name ? name : "scalar"; arrays[0] = scalar;
    return rep__write_vtk_n(path, v, nv, t, nt, scalar ? 1 : 0, names, arrays);
}

void rep_eval_free(rep_eval *e)
{
    free(e->variance);
    memset(e, 0, sizeof *e);
}

void rep_pics_free(rep_pics *p)
{
    size_t i, j;
    for (j = 0; j < 3; j++) free(p->mean[j]);
    for (i = 0; i < 4; i++) for (j = 0; j < 3; j++) { free(p->minus[i][j]); free(p->plus[i][j]); }
    memset(p, 0, sizeof *p);
}

static const unsigned char rep__bg[3] = {255, 255, 255};

/* Pictures in one camera: F the frame, fit on the points fit_pts (so a mode's -3 sd, mean and
   +3 sd share a scale). */
static char *rep__render(const double *v, size_t nv, const uint32_t *t, size_t nt, const double *scalar, double lo, double hi,
                         int w, int h, int view, const double F[9], const double *fit_pts, size_t nfit)
{
    rs_image im;
    rs_view cam;
    rs_light l;
    double R[9];
    char *s = NULL;
    if (rs_image_init(&im, w, h, rep__bg)) return NULL;
    rs_light_default(&l);
    rs_view_axes(R, view, F);
    rs_view_fit(&cam, R, fit_pts ? fit_pts : v, fit_pts ? nfit : nv, w, h, 0.05);
    if (rs_draw_mesh(&im, &cam, &l, v, nv, t, nt, scalar, lo, hi, NULL, 1) == 0) s = rs_png_data_uri(&im);
    rs_image_free(&im);
    return s;
}

char *rep_picture(const double *v, size_t nv, const uint32_t *t, size_t nt, const double *scalar, double lo, double hi,
                  int w, int h, int view)
{
    double F[9];
    rs_principal_frame(F, v, nv);
    return rep__render(v, nv, t, nt, scalar, lo, hi, w, h, view, F, NULL, 0);
}

static int rep__alloc_eval(rep_eval *ev, size_t nm)
{
    double *a = (double *)calloc(8 * (nm ? nm : 1), sizeof(double));
    if (!a) return -1;
    ev->nm = nm;
    ev->variance = a; ev->comp = a + nm; ev->comp_sd = a + 2 * nm; ev->comp_ratio = a + 3 * nm;
    ev->gen = a + 4 * nm; ev->gen_sd = a + 5 * nm; ev->spec = a + 6 * nm; ev->spec_sd = a + 7 * nm;
    return 0;
}

/* mean, +-3 sd meshes and pictures of the first modes of m */
static int rep__modes_out(const ssm_model *m, const double *var, rep_pics *pics, const char *dir, const uint32_t *tris, size_t nt)
{
    size_t N = m->n_points, nmodes = m->n_modes < 3 ? m->n_modes : 3, i, j, k;
    double *mean = (double *)malloc(sizeof(double) * 3 * N), *sh = (double *)malloc(sizeof(double) * 3 * N * 2);
    double *b = (double *)calloc(m->n_modes ? m->n_modes : 1, sizeof(double)), *fit = NULL, F[9], vmax = 0;
    char path[4200], name[64];
    int rc = -1;
    if (!mean || !sh || !b) goto done;
    for (i = 0; i < 3 * N; i++) mean[i] = (double)m->mean[i];
    for (i = 0; i < N; i++) if (var[i] > vmax) vmax = var[i];
    if (cli_join(path, sizeof path, dir, "mean", ".vtk") || rep_write_vtk(path, mean, N, tris, nt, "variance", var)) goto done;
    rs_principal_frame(F, mean, N);
    fit = (double *)malloc(sizeof(double) * 3 * N * (2 * nmodes + 1));
    if (!fit) goto done;
    memcpy(fit, mean, sizeof(double) * 3 * N);
    for (k = 0; k < nmodes; k++) {
        int s;
        for (s = 0; s < 2; s++) {
            double *x = sh + 3 * N * (size_t)s;
            memset(b, 0, sizeof(double) * m->n_modes);
            b[k] = (s ? 3.0 : -3.0) * sqrt((double)m->variances[k]);
            for (i = 0; i < 3 * N; i++) x[i] = mean[i] + b[k] * (double)m->modes[k * 3 * N + i];
            memcpy(fit + 3 * N * (1 + 2 * k + (size_t)s), x, sizeof(double) * 3 * N);
            snprintf(name, sizeof name, "mode%lu_%s3", (unsigned long)(k + 1), s ? "plus" : "minus");
            if (cli_join(path, sizeof path, dir, name, ".vtk") || rep_write_vtk(path, x, N, tris, nt, "variance", var)) goto done;
        }
    }
    if (pics && tris && nt) {
        pics->vmax = vmax; pics->n_modes = nmodes;
        for (j = 0; j < 3; j++)
            pics->mean[j] = rep__render(mean, N, tris, nt, var, 0, vmax, 240, 200, (int)j, F, fit, N * (2 * nmodes + 1));
        for (k = 0; k < nmodes; k++) {
            for (i = 0; i < 3 * N; i++) {
                sh[i] = mean[i] - 3.0 * sqrt((double)m->variances[k]) * (double)m->modes[k * 3 * N + i];
                sh[3 * N + i] = mean[i] + 3.0 * sqrt((double)m->variances[k]) * (double)m->modes[k * 3 * N + i];
            }
            for (j = 0; j < 2; j++) {   /* front and side views */
                pics->minus[k][j] = rep__render(sh, N, tris, nt, var, 0, vmax, 200, 170, (int)j, F, fit, N * (2 * nmodes + 1));
                pics->plus[k][j] = rep__render(sh + 3 * N, N, tris, nt, var, 0, vmax, 200, 170, (int)j, F, fit, N * (2 * nmodes + 1));
            }
        }
    }
    rc = 0;
done:
    free(mean); free(sh); free(b); free(fit);
    return rc;
}

static void rep__eval_progress(void *user, const char *stage, size_t done, size_t total)
{
    (void)user;
    if (done == total) cli_progress("ssm build:   %s %lu/%lu\n", stage, (unsigned long)done, (unsigned long)total);
}

/* dir/maps/<name>.vtk: each subject's corresponded mesh with the model's per-vertex variance and
   its own distance from the mean after alignment (the model's frame, mm) */
static int rep__maps(const char *dir, const char *const *names, const double *X, const int *ok, size_t K, size_t N,
                     const uint32_t *tris, size_t nt, const double *aligned, const ssm_model *m, const double *var)
{
    char mdir[4200], path[4400];
    const char *an[2] = {"variance", "deviation_mm"};
    const double *arr[2];
    double *dev = (double *)malloc(sizeof(double) * (N ? N : 1));
    size_t k, i, p;
    int rc = 0;
    if (!dev || cli_join(mdir, sizeof mdir, dir, "maps", "") || cli_mkdirs(mdir)) { free(dev); return -1; }
    arr[0] = var; arr[1] = dev;
    for (k = 0, i = 0; k < K; k++) {
        const double *a;
        if (!ok[k]) continue;
        a = aligned + 3 * N * i++;
        for (p = 0; p < N; p++) {
            double dx = a[3 * p] - (double)m->mean[3 * p], dy = a[3 * p + 1] - (double)m->mean[3 * p + 1], dz = a[3 * p + 2] - (double)m->mean[3 * p + 2];
            dev[p] = sqrt(dx * dx + dy * dy + dz * dz);
        }
        if (cli_join(path, sizeof path, mdir, names[k], ".vtk") || rep__write_vtk_n(path, X + 3 * N * k, N, tris, nt, 2, an, arr)) rc = -1;
    }
    free(dev);
    return rc;
}

int rep_model_eval(rep_eval *ev, rep_pics *pics, const char *dir, const double *X, const int *ok, size_t K, size_t N,
                   const uint32_t *tris, size_t nt, size_t samples, const char *const *names, char *err, size_t en)
{
    double *aligned = NULL;
    size_t k, Kk = 0, nm, i, p, *modes = NULL;
    double *S = NULL, *var = NULL;
    ssm_model m;
    ssm_fit_params fp;
    ssm_eval_params ep;
    ssm_eval_result res;
    ssm_result r;
    char path[4200];
    int rc = -1;
    memset(ev, 0, sizeof *ev);
    memset(&m, 0, sizeof m);
    if (pics) memset(pics, 0, sizeof *pics);
    for (k = 0; k < K; k++) Kk += ok[k] != 0;
    if (Kk < 3) { snprintf(err, en, "%lu corresponded subjects: a model needs at least 3", (unsigned long)Kk); return -1; }
    S = (double *)malloc(sizeof(double) * 3 * N * Kk);
    if (!S) { snprintf(err, en, "out of memory"); return -1; }
    for (k = 0, i = 0; k < K; k++) if (ok[k]) memcpy(S + 3 * N * i++, X + 3 * N * k, sizeof(double) * 3 * N);
    memset(&fp, 0, sizeof fp);
    fp.mode_rule = SSM_MODES_VARIANCE;
    if (names) {
        aligned = (double *)malloc(sizeof(double) * 3 * N * Kk);
        if (!aligned) { snprintf(err, en, "out of memory"); free(S); return -1; }
    }
    r = ssm_model_fit(&m, aligned, NULL, S, Kk, N, &fp, NULL);
    if (r != SSM_OK) { snprintf(err, en, "model: %s", ssm_result_string(r)); goto done; }
    nm = Kk - 1 < 10 ? Kk - 1 : 10;
    if (rep__alloc_eval(ev, nm)) { snprintf(err, en, "out of memory"); goto done; }
    ev->K = Kk; ev->N = N; ev->n_modes_model = m.n_modes; ev->total_variance = m.total_variance;
    modes = (size_t *)malloc(nm * sizeof *modes);
    var = (double *)calloc(N, sizeof(double));
    if (!modes || !var) { snprintf(err, en, "out of memory"); goto done; }
    for (i = 0; i < nm; i++) modes[i] = i + 1;
    memset(&ep, 0, sizeof ep);
    ep.n_samples = samples ? samples : 1000;
    ep.progress = rep__eval_progress;
    memset(&res, 0, sizeof res);
    res.variance = ev->variance; res.compactness = ev->comp; res.compactness_sd = ev->comp_sd;
    res.compactness_ratio = ev->comp_ratio; res.gen_mm = ev->gen; res.gen_mm_sd = ev->gen_sd;
    res.spec_mm = ev->spec; res.spec_mm_sd = ev->spec_sd;
    r = ssm_evaluate(&res, S, Kk, N, modes, nm, &ep, NULL);
    if (r != SSM_OK) { snprintf(err, en, "evaluation: %s", ssm_result_string(r)); goto done; }
    /* per-vertex variance of the model: sum over kept modes of lambda_m |phi_m,i|^2 (mm^2) */
    for (k = 0; k < m.n_modes; k++)
        for (p = 0; p < N; p++) {
            const ssm_real *ph = m.modes + k * 3 * N + 3 * p;
            var[p] += (double)m.variances[k] * ((double)ph[0] * ph[0] + (double)ph[1] * ph[1] + (double)ph[2] * ph[2]);
        }
    if (cli_join(path, sizeof path, dir, "model", ".ssm") || ssm_model_save_file(&m, path) != SSM_OK) {
        snprintf(err, en, "%s: cannot write the model", path); goto done;
    }
    if (rep__modes_out(&m, var, pics, dir, tris, nt)) { snprintf(err, en, "%s: cannot write the mode meshes", dir); goto done; }
    if (names && rep__maps(dir, names, X, ok, K, N, tris, nt, aligned, &m, var)) { snprintf(err, en, "%s/maps: cannot write", dir); goto done; }
    rc = 0;
done:
    if (rc) rep_eval_free(ev);
    ssm_model_free(&m);
    free(S); free(modes); free(var); free(aligned);
    return rc;
}

int rep_eval_augmented(rep_eval *ev, const double *X, const int *ok, size_t K, size_t N, const double *XA, size_t na,
                       const size_t *src, size_t samples, char *err, size_t en)
{
    size_t k, Kk = 0, nm, i, *modes = NULL, *srcs = NULL;
    double *S = NULL;
    ssm_eval_params ep;
    ssm_eval_result res;
    ssm_result r;
    int rc = -1;
    memset(ev, 0, sizeof *ev);
    for (k = 0; k < K; k++) Kk += ok[k] != 0;
    if (Kk < 3 || !na) { snprintf(err, en, "augmentation needs at least 3 real subjects and 1 artificial shape"); return -1; }
    S = (double *)malloc(sizeof(double) * 3 * N * (Kk + na));
    srcs = (size_t *)malloc(sizeof(size_t) * na);
    nm = Kk + na - 1 < 10 ? Kk + na - 1 : 10;   /* as `ssm eval --augment` */
    modes = (size_t *)malloc(sizeof(size_t) * nm);
    if (!S || !srcs || !modes || rep__alloc_eval(ev, nm)) { snprintf(err, en, "out of memory"); goto done; }
    for (k = 0, i = 0; k < K; k++) if (ok[k]) memcpy(S + 3 * N * i++, X + 3 * N * k, sizeof(double) * 3 * N);
    memcpy(S + 3 * N * Kk, XA, sizeof(double) * 3 * N * na);
    for (i = 0; i < na; i++) srcs[i] = src ? src[i] : (size_t)-1;
    for (i = 0; i < nm; i++) modes[i] = i + 1;
    ev->K = Kk + na; ev->N = N;
    memset(&ep, 0, sizeof ep);
    ep.n_samples = samples ? samples : 1000;
    ep.n_train_only = na; ep.train_only_source = srcs;
    memset(&res, 0, sizeof res);
    res.variance = ev->variance; res.compactness = ev->comp; res.compactness_sd = ev->comp_sd;
    res.compactness_ratio = ev->comp_ratio; res.gen_mm = ev->gen; res.gen_mm_sd = ev->gen_sd;
    res.spec_mm = ev->spec; res.spec_mm_sd = ev->spec_sd;
    r = ssm_evaluate(&res, S, Kk + na, N, modes, nm, &ep, NULL);
    if (r != SSM_OK) { snprintf(err, en, "evaluation with augmentation: %s", ssm_result_string(r)); goto done; }
    {
        double tot = 0;
        for (i = 0; i < nm; i++) if (ev->comp_ratio[i] > 0 && ev->comp_ratio[i] <= 1) tot = ev->comp[i] / ev->comp_ratio[i];
        ev->total_variance = tot;
        for (i = 0; i < nm && ev->comp_ratio[i] < 0.98; i++) {}
        ev->n_modes_model = i < nm ? i + 1 : nm;
    }
    rc = 0;
done:
    if (rc) rep_eval_free(ev);
    free(S); free(srcs); free(modes);
    return rc;
}

/* ---------------------------------------------------------------- metrics.json */
static void rep__jnum(FILE *f, double x)
{
    if (isfinite(x)) fprintf(f, "%.6g", x); else fprintf(f, "null");
}

static void rep__jarr(FILE *f, const char *key, const double *v, size_t n, const char *sep)
{
    size_t i;
    fprintf(f, "\"%s\": [", key);
    for (i = 0; i < n; i++) { if (i) fprintf(f, ", "); rep__jnum(f, v[i]); }
    fprintf(f, "]%s", sep);
}

static void rep__jeval(FILE *f, const rep_eval *e)
{
    size_t i;
    if (!e->nm) { fprintf(f, "null"); return; }
    fprintf(f, "{\"shapes\": %lu, \"points\": %lu, \"modes_98\": %lu, \"total_variance\": ", (unsigned long)e->K,
            (unsigned long)e->N, (unsigned long)e->n_modes_model);
    rep__jnum(f, e->total_variance);
    fprintf(f, ",\n        \"modes\": [");
    for (i = 0; i < e->nm; i++) fprintf(f, "%s%lu", i ? ", " : "", (unsigned long)(i + 1));
    fprintf(f, "],\n        ");
    rep__jarr(f, "variance", e->variance, e->nm, ",\n        ");
    rep__jarr(f, "compactness", e->comp, e->nm, ", ");
    rep__jarr(f, "compactness_sd", e->comp_sd, e->nm, ",\n        ");
    rep__jarr(f, "compactness_ratio", e->comp_ratio, e->nm, ",\n        ");
    rep__jarr(f, "generalization_mm", e->gen, e->nm, ", ");
    rep__jarr(f, "generalization_mm_sd", e->gen_sd, e->nm, ",\n        ");
    rep__jarr(f, "specificity_mm", e->spec, e->nm, ", ");
    rep__jarr(f, "specificity_mm_sd", e->spec_sd, e->nm, "}");
}

static FILE *rep__open_tmp(const char *path, char *tmp, size_t n, char *err, size_t en)
{
    FILE *f;
    snprintf(tmp, n, "%s.tmp", path);
    f = fopen(tmp, "w");
    if (!f) snprintf(err, en, "%s: cannot write", tmp);
    return f;
}

static int rep__close_tmp(FILE *f, const char *tmp, const char *path, char *err, size_t en)
{
    int ok = !ferror(f);
    if (fclose(f) != 0) ok = 0;
    if (!ok || rename(tmp, path) != 0) { remove(tmp); snprintf(err, en, "%s: cannot write", path); return -1; }
    return 0;
}

int rep_write_metrics(const char *path, const rep_build *b, char *err, size_t en)
{
    char tmp[4200];
    FILE *f = rep__open_tmp(path, tmp, sizeof tmp, err, en);
    size_t i, k;
    if (!f) return -1;
    fprintf(f, "{\n  \"title\": "); cli_json_string(f, b->title ? b->title : "ssm build");
    fprintf(f, ",\n  \"convention\": \"mean per-vertex Euclidean distance (mm); compactness in mm^2\",\n  \"excluded\": ");
    cli_json_string(f, b->excluded);
    fprintf(f, ",\n  \"seconds\": %.2f,\n  \"methods\": [\n", b->seconds);
    for (i = 0; i < b->n_methods; i++) {
        const rep_method *m = &b->m[i];
        fprintf(f, "    {\"method\": "); cli_json_string(f, m->name);
        fprintf(f, ", \"template\": "); cli_json_string(f, m->tmpl);
        fprintf(f, ", \"subjects\": %lu, \"corresponded\": %lu, \"failed\": %lu, \"flagged\": %lu, \"resumed\": %lu, \"seconds\": %.2f,\n",
                (unsigned long)m->K, (unsigned long)m->n_ok, (unsigned long)m->n_failed, (unsigned long)m->n_flagged,
                (unsigned long)m->n_resumed, m->seconds);
        fprintf(f, "      \"correspondence_error_mm\": "); rep__jnum(f, m->corr_mean);
        fprintf(f, ", \"correspondence_error_p90_mm\": "); rep__jnum(f, m->corr_max);
        fprintf(f, ", \"naive_reference_mm\": "); rep__jnum(f, m->naive_mean);
        fprintf(f, ",\n      \"model\": "); rep__jeval(f, &m->all);
        fprintf(f, ",\n      \"model_after_exclusion\": ");
        if (m->has_after) rep__jeval(f, &m->after); else fprintf(f, "null");
        fprintf(f, ",\n      \"augmentation\": ");
        if (m->has_aug) cli_json_string(f, m->aug_label); else fprintf(f, "null");
        fprintf(f, ",\n      \"model_augmented\": ");
        if (m->has_aug) rep__jeval(f, &m->aug); else fprintf(f, "null");
        fprintf(f, ",\n      \"per_subject\": [");
        for (k = 0; k < m->K; k++) {
            const rep_subject *s = &m->subj[k];
            fprintf(f, "%s\n        {\"name\": ", k ? "," : ""); cli_json_string(f, s->name);
            fprintf(f, ", \"ok\": %s, \"excluded\": %s, \"resumed\": %s, \"mean_distance_mm\": ", s->ok ? "true" : "false",
                    s->excluded ? "true" : "false", s->resumed ? "true" : "false");
            rep__jnum(f, s->mean_mm);
            fprintf(f, ", \"correspondence_error_mm\": "); rep__jnum(f, s->corr_mm);
            fprintf(f, ", \"flags\": "); cli_json_string(f, s->flags);
            fprintf(f, ", \"error\": ");
            if (s->ok) fprintf(f, "null"); else cli_json_string(f, s->error);
            fprintf(f, "}");
        }
        fprintf(f, "]}%s\n", i + 1 < b->n_methods ? "," : "");
    }
    fprintf(f, "  ]\n}\n");
    return rep__close_tmp(f, tmp, path, err, en);
}

/* ---------------------------------------------------------------- report.html */
static void rep__esc(FILE *f, const char *s)
{
    for (; s && *s; s++) {
        switch (*s) {
        case '<': fputs("&lt;", f); break;
        case '>': fputs("&gt;", f); break;
        case '&': fputs("&amp;", f); break;
        case '"': fputs("&quot;", f); break;
        default: fputc(*s, f);
        }
    }
}

static const char *rep__colours[] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"};

typedef struct rep__series { const char *label; const char *colour; int dashed; const double *y, *sd; size_t n; } rep__series;

static double rep__nice(double range)
{
    double e = pow(10, floor(log10(range > 0 ? range : 1))), f = range / e;
    return (f <= 1 ? 1 : f <= 2 ? 2 : f <= 5 ? 5 : 10) * e;
}

/* One SVG line plot with +-sd bars against M = 1..n. */
static void rep__plot(FILE *f, const char *title, const char *ylab, const rep__series *s, size_t ns)
{
    const double W = 410, H = 280, L = 62, R = 16, T = 30, B = 44;
    double ymin = HUGE_VAL, ymax = -HUGE_VAL, step, y0, y1, t;
    size_t i, j, nmax = 1;
    for (i = 0; i < ns; i++) {
        if (s[i].n > nmax) nmax = s[i].n;
        for (j = 0; j < s[i].n; j++) {
            double sd = s[i].sd && isfinite(s[i].sd[j]) ? s[i].sd[j] : 0;
            if (!isfinite(s[i].y[j])) continue;
            if (s[i].y[j] - sd < ymin) ymin = s[i].y[j] - sd;
            if (s[i].y[j] + sd > ymax) ymax = s[i].y[j] + sd;
        }
    }
    if (!(ymax >= ymin)) { ymin = 0; ymax = 1; }
    if (ymin > 0 && ymin < 0.5 * ymax) ymin = 0;
    if (ymin < 0) {   /* an sd bar below zero of a non-negative measure: the axis starts at 0 */
        int neg = 0;
        for (i = 0; i < ns; i++) for (j = 0; j < s[i].n; j++) neg |= s[i].y[j] < 0;
        if (!neg) ymin = 0;
    }
    if (ymax - ymin < 1e-12) { ymax += 0.5; ymin -= 0.5; }
    step = rep__nice((ymax - ymin) / 5);
    y0 = floor(ymin / step) * step; y1 = ceil(ymax / step) * step;
    if (y1 <= y0) y1 = y0 + step;
#define PX(m) (L + ((nmax > 1) ? ((double)(m) - 1) / (double)(nmax - 1) : 0.5) * (W - L - R))
#define PY(v) (T + (1 - ((v) - y0) / (y1 - y0)) * (H - T - B))
    fprintf(f, "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"%.0f\" height=\"%.0f\" viewBox=\"0 0 %.0f %.0f\" class=\"plot\">\n", W, H, W, H);
    fprintf(f, "<text x=\"%.0f\" y=\"18\" text-anchor=\"middle\" font-size=\"14\" font-weight=\"bold\">", W / 2);
    rep__esc(f, title);
    fprintf(f, "</text>\n<rect x=\"%.0f\" y=\"%.0f\" width=\"%.0f\" height=\"%.0f\" fill=\"none\" stroke=\"#999\"/>\n", L, T, W - L - R, H - T - B);
    for (t = y0; t <= y1 + 0.5 * step; t += step) {
        fprintf(f, "<line x1=\"%.1f\" x2=\"%.1f\" y1=\"%.1f\" y2=\"%.1f\" stroke=\"#e5e5e5\"/>", L, W - R, PY(t), PY(t));
        fprintf(f, "<text x=\"%.1f\" y=\"%.1f\" text-anchor=\"end\" font-size=\"11\">%g</text>\n", L - 4, PY(t) + 4, fabs(t) < 1e-12 * step ? 0.0 : t);
    }
    for (j = 1; j <= nmax; j++)
        fprintf(f, "<text x=\"%.1f\" y=\"%.1f\" text-anchor=\"middle\" font-size=\"11\">%lu</text>", PX(j), H - B + 15, (unsigned long)j);
    fprintf(f, "\n<text x=\"%.1f\" y=\"%.1f\" text-anchor=\"middle\" font-size=\"12\">number of modes M</text>\n", (L + W - R) / 2, H - 8);
    fprintf(f, "<text transform=\"translate(14 %.1f) rotate(-90)\" text-anchor=\"middle\" font-size=\"12\">", (T + H - B) / 2);
    rep__esc(f, ylab);
    fprintf(f, "</text>\n");
    for (i = 0; i < ns; i++) {
        int first = 1;
        fprintf(f, "<polyline fill=\"none\" stroke=\"%s\" stroke-width=\"2\"%s points=\"", s[i].colour,
                s[i].dashed == 2 ? " stroke-dasharray=\"2 3\"" : s[i].dashed ? " stroke-dasharray=\"6 4\"" : "");
        for (j = 0; j < s[i].n; j++) {
            if (!isfinite(s[i].y[j])) continue;
            fprintf(f, "%s%.1f,%.1f", first ? "" : " ", PX(j + 1), PY(s[i].y[j]));
            first = 0;
        }
        fprintf(f, "\"/>\n");
        for (j = 0; j < s[i].n; j++) {
            double sd = s[i].sd && isfinite(s[i].sd[j]) ? s[i].sd[j] : 0;
            if (!isfinite(s[i].y[j])) continue;
            fprintf(f, "<circle cx=\"%.1f\" cy=\"%.1f\" r=\"2.5\" fill=\"%s\"/>", PX(j + 1), PY(s[i].y[j]), s[i].colour);
            if (sd > 0)
                fprintf(f, "<line x1=\"%.1f\" x2=\"%.1f\" y1=\"%.1f\" y2=\"%.1f\" stroke=\"%s\" stroke-opacity=\"0.6\"/>", PX(j + 1), PX(j + 1),
                        PY(s[i].y[j] - sd), PY(s[i].y[j] + sd), s[i].colour);
        }
        fprintf(f, "\n<line x1=\"%.1f\" x2=\"%.1f\" y1=\"%.1f\" y2=\"%.1f\" stroke=\"%s\" stroke-width=\"2\"%s/>", L + 10, L + 30,
                T + 14 + 16.0 * (double)i, T + 14 + 16.0 * (double)i, s[i].colour,
                s[i].dashed == 2 ? " stroke-dasharray=\"2 3\"" : s[i].dashed ? " stroke-dasharray=\"6 4\"" : "");
        fprintf(f, "<text x=\"%.1f\" y=\"%.1f\" font-size=\"11\">", L + 35, T + 18 + 16.0 * (double)i);
        rep__esc(f, s[i].label);
        fprintf(f, "</text>\n");
    }
    fprintf(f, "</svg>\n");
#undef PX
#undef PY
}

static void rep__colourbar(FILE *f, double vmax, const char *label, size_t id)
{
    int i;
    fprintf(f, "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"420\" height=\"52\" viewBox=\"0 0 420 52\">"
               "<defs><linearGradient id=\"vir%lu\" x1=\"0\" x2=\"1\" y1=\"0\" y2=\"0\">", (unsigned long)id);
    for (i = 0; i <= 10; i++) {
        unsigned char c[3];
        rs_viridis(i / 10.0, c);
        fprintf(f, "<stop offset=\"%d%%\" stop-color=\"#%02x%02x%02x\"/>", 10 * i, c[0], c[1], c[2]);
    }
    fprintf(f, "</linearGradient></defs><rect x=\"10\" y=\"4\" width=\"400\" height=\"14\" fill=\"url(#vir%lu)\"/>", (unsigned long)id);
    fprintf(f, "<text x=\"10\" y=\"31\" font-size=\"11\">0</text><text x=\"410\" y=\"31\" font-size=\"11\" text-anchor=\"end\">%.3g</text>"
               "<text x=\"210\" y=\"47\" font-size=\"11\" text-anchor=\"middle\">", vmax);
    rep__esc(f, label);
    fprintf(f, "</text></svg>\n");
}

static void rep__img(FILE *f, const char *uri, const char *alt)
{
    if (!uri) return;
    fprintf(f, "<img src=\"%s\" alt=\"", uri);
    rep__esc(f, alt);
    fprintf(f, "\">");
}

/* value +- sd, or a dash */
static void rep__cell(FILE *f, double v, double sd)
{
    if (!isfinite(v)) { fprintf(f, "<td>&ndash;</td>"); return; }
    if (isfinite(sd)) fprintf(f, "<td>%.4g &plusmn; %.3g</td>", v, sd); else fprintf(f, "<td>%.4g</td>", v);
}

/* One measure (C, G or S) per M for every method (and the after-exclusion models). */
static void rep__table(FILE *f, const rep_build *b, int which, const char *caption)
{
    size_t i, j, nmax = 0;
    for (i = 0; i < b->n_methods; i++) if (b->m[i].all.nm > nmax) nmax = b->m[i].all.nm;
    fprintf(f, "<table class=\"num\"><caption>");
    rep__esc(f, caption);
    fprintf(f, "</caption><tr><th>M</th>");
    for (i = 0; i < b->n_methods; i++) {
        if (!b->m[i].all.nm) continue;
        fprintf(f, "<th>"); rep__esc(f, b->m[i].name); fprintf(f, "</th>");
        if (b->m[i].has_after) { fprintf(f, "<th>"); rep__esc(f, b->m[i].name); fprintf(f, " after exclusion</th>"); }
        if (b->m[i].has_aug) { fprintf(f, "<th>"); rep__esc(f, b->m[i].name); fprintf(f, " "); rep__esc(f, b->m[i].aug_label); fprintf(f, "</th>"); }
    }
    fprintf(f, "</tr>\n");
    for (j = 0; j < nmax; j++) {
        fprintf(f, "<tr><td>%lu</td>", (unsigned long)(j + 1));
        for (i = 0; i < b->n_methods; i++) {
            const rep_eval *e[3];
            int n = 1, q;
            if (!b->m[i].all.nm) continue;
            e[0] = &b->m[i].all;
            if (b->m[i].has_after) e[n++] = &b->m[i].after;
            if (b->m[i].has_aug) e[n++] = &b->m[i].aug;
            for (q = 0; q < n; q++) {
                if (j >= e[q]->nm) { fprintf(f, "<td>&ndash;</td>"); continue; }
                if (which == 0) rep__cell(f, e[q]->comp[j], e[q]->comp_sd[j]);
                else if (which == 1) rep__cell(f, e[q]->gen[j], e[q]->gen_sd[j]);
                else rep__cell(f, e[q]->spec[j], e[q]->spec_sd[j]);
            }
        }
        fprintf(f, "</tr>\n");
    }
    fprintf(f, "</table>\n");
}

static void rep__plots(FILE *f, const rep_build *b)
{
    rep__series s[16];
    size_t i, ns, which;
    static const char *titles[3] = {"Compactness C(M)", "Generalisation G(M)", "Specificity S(M)"};
    static const char *ylabs[3] = {"sum of the first M variances (mm\xc2\xb2)", "leave-one-out error (mm)", "distance to nearest training shape (mm)"};
    char labels[16][192];
    fprintf(f, "<div class=\"plots\">\n");
    for (which = 0; which < 3; which++) {
        ns = 0;
        for (i = 0; i < b->n_methods && ns + 3 <= 16; i++) {
            const rep_method *m = &b->m[i];
            int q;
            if (!m->all.nm) continue;
            for (q = 0; q < 3 && ns < 16; q++) {
                const rep_eval *e = q == 2 ? &m->aug : q ? &m->after : &m->all;
                if ((q == 1 && !m->has_after) || (q == 2 && !m->has_aug)) continue;
                snprintf(labels[ns], sizeof labels[ns], "%s%s%s (K = %lu)", m->name, q == 1 ? " after exclusion" : q == 2 ? " " : "",
                         q == 2 ? m->aug_label : "", (unsigned long)e->K);
                s[ns].label = labels[ns]; s[ns].colour = rep__colours[i % 6]; s[ns].dashed = q; s[ns].n = e->nm;
                s[ns].y = which == 0 ? e->comp : which == 1 ? e->gen : e->spec;
                s[ns].sd = which == 0 ? e->comp_sd : which == 1 ? e->gen_sd : e->spec_sd;
                ns++;
            }
        }
        rep__plot(f, titles[which], ylabs[which], s, ns);
    }
    fprintf(f, "</div>\n");
}

static void rep__summary(FILE *f, const rep_build *b)
{
    size_t i;
    int gt = 0;
    for (i = 0; i < b->n_methods; i++) gt |= isfinite(b->m[i].corr_mean);
    fprintf(f, "<table><caption>Summary (G and S at M = min(K-1, 5); mean per-vertex distance, mm)</caption>"
               "<tr><th>method</th><th>subjects</th><th>corresponded</th><th>failed</th><th>flagged</th>%s"
               "<th>modes (98%%)</th><th>G(M)</th><th>S(M)</th><th>time (s)</th></tr>\n",
            gt ? "<th>correspondence error vs truth (mean / worst subject, mm)</th><th>ideal naive reference (mm)</th>" : "");
    for (i = 0; i < b->n_methods; i++) {
        const rep_method *m = &b->m[i];
        int q;
        for (q = 0; q < 3; q++) {   /* the model of all, after --exclude, with --augment */
            const rep_eval *e = q == 2 ? &m->aug : q ? &m->after : &m->all;
            size_t j = e->nm < 5 ? e->nm : 5;
            char lab[96];
            if ((q == 1 && !m->has_after) || (q == 2 && !m->has_aug)) continue;
            snprintf(lab, sizeof lab, "%s%s", q == 2 ? " " : q ? ", after exclusion" : (m->has_after || m->has_aug) ? ", all" : "",
                     q == 2 ? m->aug_label : "");
            if (m->has_after || m->has_aug) snprintf(lab + strlen(lab), sizeof lab - strlen(lab), " (K = %lu)", (unsigned long)e->K);
            fprintf(f, "<tr><td><a href=\"#m-%s\">", m->name); rep__esc(f, m->name);
            fprintf(f, "</a>%s</td><td>%lu</td><td>%lu</td><td%s>%lu</td><td%s>%lu</td>", lab,
                    (unsigned long)m->K, (unsigned long)m->n_ok, m->n_failed ? " class=\"bad\"" : "", (unsigned long)m->n_failed,
                    m->n_flagged ? " class=\"warn\"" : "", (unsigned long)m->n_flagged);
            if (gt) {
                if (isfinite(m->corr_mean)) fprintf(f, "<td><b>%.3f</b> / %.3f</td>", m->corr_mean, m->corr_max); else fprintf(f, "<td>&ndash;</td>");
                if (isfinite(m->naive_mean)) fprintf(f, "<td>%.3f</td>", m->naive_mean); else fprintf(f, "<td>&ndash;</td>");
            }
            if (j) {
                fprintf(f, "<td>%lu</td>", (unsigned long)e->n_modes_model);
                rep__cell(f, e->gen[j - 1], e->gen_sd[j - 1]);
                rep__cell(f, e->spec[j - 1], e->spec_sd[j - 1]);
            } else {
                fprintf(f, "<td>&ndash;</td><td>&ndash;</td><td>&ndash;</td>");
            }
            fprintf(f, "<td>%.1f</td></tr>\n", m->seconds);
        }
    }
    fprintf(f, "</table>\n");
}

static void rep__qc(FILE *f, const rep_method *m)
{
    size_t k;
    int gt = 0;
    for (k = 0; k < m->K; k++) gt |= isfinite(m->subj[k].corr_mm);
    fprintf(f, "<table class=\"qc\"><caption>Quality control: ");
    rep__esc(f, m->name);
    fprintf(f, " (DIR/%s/qc.json; flagged rows in orange, failures in red; a correspondence error above the ideal naive reference in red)</caption>"
               "<tr><th>subject</th><th>status</th><th>distance to own surface, mean / max (mm)</th>%s<th>seconds</th><th>flags or error</th><th>picture</th></tr>\n",
            m->name, gt ? "<th>correspondence error vs truth (mm)</th>" : "");
    for (k = 0; k < m->K; k++) {
        const rep_subject *s = &m->subj[k];
        const char *cls = !s->ok ? "bad" : s->flags[0] ? "warn" : s->excluded ? "excl" : "";
        fprintf(f, "<tr class=\"%s\"><td>", cls); rep__esc(f, s->name);
        fprintf(f, "</td><td>%s%s%s</td>", s->ok ? "ok" : "FAILED", s->excluded ? ", excluded" : "", s->resumed ? ", resumed" : "");
        if (isfinite(s->mean_mm) && isfinite(s->max_mm)) fprintf(f, "<td>%.3f / %.3f</td>", s->mean_mm, s->max_mm);
        else if (isfinite(s->mean_mm)) fprintf(f, "<td>%.3f / &ndash;</td>", s->mean_mm);
        else fprintf(f, "<td>&ndash;</td>");
        if (gt) {   /* worse than the ideal naive reference: red */
            if (isfinite(s->corr_mm)) fprintf(f, "<td%s>%.3f</td>", isfinite(m->naive_mean) && s->corr_mm > m->naive_mean ? " class=\"bad\"" : "", s->corr_mm);
            else fprintf(f, "<td>&ndash;</td>");
        }
        if (isfinite(s->seconds)) fprintf(f, "<td>%.2f</td>", s->seconds); else fprintf(f, "<td>&ndash;</td>");
        fprintf(f, "<td>"); rep__esc(f, s->ok ? s->flags : s->error); fprintf(f, "</td><td>");
        rep__img(f, s->picture, s->name);
        fprintf(f, "</td></tr>\n");
    }
    fprintf(f, "</table>\n");
}

static void rep__pictures(FILE *f, const rep_method *m, size_t id)
{
    const rep_pics *p = &m->pics;
    static const char *views[3] = {"front", "side", "top"};
    size_t k, j;
    if (!p->mean[0]) return;
    fprintf(f, "<h3>Mean shape and modes (%s model), coloured by per-vertex variance</h3>\n<div class=\"pics\">", m->has_after ? "after exclusion" : "all subjects");
    for (j = 0; j < 3; j++) {
        fprintf(f, "<figure>"); rep__img(f, p->mean[j], "mean");
        fprintf(f, "<figcaption>mean, %s</figcaption></figure>", views[j]);
    }
    fprintf(f, "</div>\n");
    rep__colourbar(f, p->vmax, "per-vertex variance (mm\xc2\xb2), sum over the kept modes", id);
    for (k = 0; k < p->n_modes; k++) {
        fprintf(f, "<div class=\"pics\">");
        for (j = 0; j < 2; j++) {
            fprintf(f, "<figure>"); rep__img(f, p->minus[k][j], "-3 sd");
            fprintf(f, "<figcaption>mode %lu, &minus;3 sd, %s</figcaption></figure>", (unsigned long)(k + 1), views[j]);
            fprintf(f, "<figure>"); rep__img(f, p->plus[k][j], "+3 sd");
            fprintf(f, "<figcaption>mode %lu, +3 sd, %s</figcaption></figure>", (unsigned long)(k + 1), views[j]);
        }
        fprintf(f, "</div>\n");
    }
}

int rep_write_html(const char *path, const rep_build *b, char *err, size_t en)
{
    char tmp[4200], when[64];
    FILE *f = rep__open_tmp(path, tmp, sizeof tmp, err, en);
    size_t i;
    time_t now = time(NULL);
    struct tm *tm = gmtime(&now);
    if (!f) return -1;
    if (!tm || !strftime(when, sizeof when, "%Y-%m-%d %H:%M UTC", tm)) strcpy(when, "");
    fprintf(f, "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>");
    rep__esc(f, b->title ? b->title : "ssm build report");
    fprintf(f, "</title>\n<style>\nbody{font-family:sans-serif;margin:1.5em;max-width:1400px;color:#222}\n"
               "table{border-collapse:collapse;margin:0.8em 0}td,th{border:1px solid #ccc;padding:3px 7px;font-size:13px;text-align:left}\n"
               "caption{text-align:left;font-weight:bold;padding:4px 0;white-space:nowrap}.tables{display:flex;flex-wrap:wrap;gap:2em}tr.bad{background:#f8c8c8}tr.warn{background:#ffe0b0}tr.excl{color:#888}\n"
               "td.bad{background:#f8c8c8}td.warn{background:#ffe0b0}.plots svg{margin:4px;border:1px solid #eee}\n"
               ".pics{display:flex;flex-wrap:wrap}figure{margin:4px}figcaption{font-size:12px;text-align:center}\n"
               "table.qc img{max-height:120px}code{background:#f4f4f4;padding:1px 3px}\n</style></head><body>\n<h1>");
    rep__esc(f, b->title ? b->title : "ssm build report");
    fprintf(f, "</h1>\n<p>%s. Output directory <code>", when);
    rep__esc(f, b->out_dir);
    fprintf(f, "</code>; command <code>");
    rep__esc(f, b->command);
    fprintf(f, "</code>; %.1f s in all.%s", b->seconds, b->excluded[0] ? " Excluded by <code>--exclude</code>: " : "");
    rep__esc(f, b->excluded);
    fprintf(f, "</p>\n<p>Figures in the mean per-vertex distance convention (mm; compactness in mm&sup2;), "
               "each method's model fitted with similarity GPA and PCA on its corresponded subjects, M = 1..min(K-1, 10), "
               "sd over shapes (generalisation, leave-one-out) and samples (specificity). Ground-truth correspondence error, where shown, is the "
               "distance between a method's point on a subject and the true correspondent of its point on the template.</p>\n");
    rep__summary(f, b);
    fprintf(f, "<h2>Model quality</h2>\n");
    rep__plots(f, b);
    fprintf(f, "<div class=\"tables\">\n");
    rep__table(f, b, 0, "Compactness C(M) (mm\xc2\xb2, mean \xc2\xb1 sd)");
    rep__table(f, b, 1, "Generalisation G(M) (mm, mean \xc2\xb1 sd over left-out shapes)");
    rep__table(f, b, 2, "Specificity S(M) (mm, mean \xc2\xb1 sd over samples)");
    fprintf(f, "</div>\n");
    for (i = 0; i < b->n_methods; i++) {
        const rep_method *m = &b->m[i];
        fprintf(f, "<h2 id=\"m-%s\">Method ", m->name); rep__esc(f, m->name);
        fprintf(f, "</h2>\n<p>Template <code>"); rep__esc(f, m->tmpl);
        fprintf(f, "</code>; corresponded meshes, <code>model.ssm</code>, <code>mean.vtk</code> and <code>mode&lt;m&gt;_minus3.vtk</code> / "
                   "<code>_plus3.vtk</code> (per-vertex variance scalars) in <code>%s/</code>.</p>\n", m->name);
        rep__pictures(f, m, i);
        rep__qc(f, m);
    }
    fprintf(f, "<p style=\"font-size:12px;color:#666\">Written by shapekit <code>ssm build</code>: self-contained, no scripts, no network.</p>\n</body></html>\n");
    return rep__close_tmp(f, tmp, path, err, en);
}
