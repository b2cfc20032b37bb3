/* ssm build: from label volumes or meshes to a model a person can look at, in one run:
   correspondence (the tool's own `ssm correspond`, once per method) into DIR/<method>/, model,
   evaluation, mean and +-3 sd meshes, DIR/metrics.json and DIR/report.html (report.c).

   Resumable per subject: every subject of every method is registered pairwise against a fixed
   template (`--template`, else the first input), so its result depends on nothing but its own
   input, the template and the options; DIR/<method>/.stamps/<name>.stamp holds a hash of those
   (paths, sizes and modification times of the input and the template, the options) and the
   subject's qc.json record, and a later run with the same hash reuses the mesh. The
   population-level steps of `ssm correspond` (template nearest the mean, groupwise rounds,
   entropy steps) would make every subject depend on every other, so build runs with
   `--groupwise 0` by default, in batches (an interrupted run keeps each finished batch).
   `--groupwise N` runs the template re-estimation rounds too (as correspond does): every
   subject then depends on every input, so the stamps hash all of them, one correspond call
   takes every subject, and a run is resumed whole or redone whole. The model and evaluation
   are recomputed every run (seconds). docs/report.md has the files and fields. */
#define _POSIX_C_SOURCE 200809L
#include "report.h"
#include "cli.h"
#include "jobs.h"
#include "shape_io.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

/* Methods build knows (`ssm correspond --method NAME`); a method added to correspond later is
   added here with available = 1, or listed with 0 to be refused with its note. "all" means
   every available method. */
static const struct { const char *name; int available; const char *note; } build_methods[] = {
    {"gadsm", 1, "the seed method (placement, NICP, fold guard); label volumes only"},
    {"nicp", 1, "placement + optimal-step non-rigid ICP"},
    {"naive", 1, "placement + closest point (the reference to beat)"},
    {"demons", 1, "conformal maps + Spherical Demons (sph_demons.h); genus-0 surfaces"},
    {"uniform", 1, "farthest points + spherical Delaunay (sph_demons.h); genus-0 surfaces"},
};
#define BUILD_NMETHODS (sizeof build_methods / sizeof build_methods[0])
static const int build_have_augment_ccbd = 1;   /* `ssm augment --method ccbd|nrm` (ccbd.h) */
/* The correspondence entry point: `ssm correspond` with every method (jobs.h). */
static int (*const build_correspond_cmd)(int, char **) = cmd_correspond_all;
/* demons / uniform have no groupwise stage (and no --groupwise option) */
static int build_has_groupwise(const char *m) { return strcmp(m, "demons") && strcmp(m, "uniform"); }

/* FNV-1a, 64 bit */
static uint64_t build_hash(uint64_t h, const void *p, size_t n)
{
    const unsigned char *s = (const unsigned char *)p;
    size_t i;
    for (i = 0; i < n; i++) { h ^= s[i]; h *= 1099511628211ull; }
    return h;
}
static uint64_t build_hash_str(uint64_t h, const char *s) { return build_hash(h, s, strlen(s) + 1); }
static uint64_t build_hash_file(uint64_t h, const char *path)
{
    struct stat st;
    long long v[3] = {-1, -1, -1};
    if (stat(path, &st) == 0) { v[0] = (long long)st.st_size; v[1] = (long long)st.st_mtime; v[2] = (long long)st.st_ino; }
    h = build_hash_str(h, path);
    return build_hash(h, v, sizeof v);
}

static int build_file_exists(const char *p) { struct stat st; return stat(p, &st) == 0 && S_ISREG(st.st_mode); }
static long long build_file_size(const char *p) { struct stat st; return stat(p, &st) == 0 ? (long long)st.st_size : -1; }

static double build_median(double *v, size_t n)
{
    size_t i, j;
    for (i = 1; i < n; i++) for (j = i; j > 0 && v[j - 1] > v[j]; j--) { double t = v[j]; v[j] = v[j - 1]; v[j - 1] = t; }
    return n ? (n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2])) : NAN;
}

static void build_append(char *buf, size_t n, const char *text)
{
    size_t l = strlen(buf);
    if (l + 2 < n) snprintf(buf + l, n - l, "%s%s", l ? "; " : "", text);
}

static void build_add_flag(char *buf, size_t n, const char *fmt, double x, double lim)
{
    char t[160];
    snprintf(t, sizeof t, fmt, x, lim);
    build_append(buf, n, t);
}

/* Flags of one subject record: gadsm writes its own; for the other methods the same thresholds
   where the fields exist (cli.h). */
static void build_flags(const rj_val *rec, char *buf, size_t n)
{
    const char *own = rj_str(rj_get(rec, "flags"));
    double md = rj_num(rj_get(rec, "mean_distance_mm"), NAN), g = rj_num(rj_get(rec, "surface_genus"), 0);
    double c = rj_num(rj_get(rec, "surface_components"), 1), turn = rj_num(rj_get(rec, "placement_rotation_deg"), 0);
    buf[0] = 0;
    if (rj_get(rec, "flags")) { snprintf(buf, n, "%s", own ? own : ""); return; }
    if (md > CLI_QC_MEAN_MM) build_add_flag(buf, n, "mean distance %.3g mm > %.3g", md, CLI_QC_MEAN_MM);
    if (g > 0) build_add_flag(buf, n, "surface genus %.0f (> %.0f)", g, 0);
    if (c > 1) build_add_flag(buf, n, "surface has %.0f pieces (> %.0f)", c, 1);
    if (turn > CLI_QC_TURN_DEG) build_add_flag(buf, n, "placement turned %.3g deg > %.3g", turn, CLI_QC_TURN_DEG);
}

typedef struct build_subj {
    char name[128];
    const char *input;
    uint64_t stamp;
    int ok, resumed, excluded;
    char *record;              /* the subject's qc.json record (malloc'd text) */
    char error[256];
} build_subj;

static int build_load_stamp(const char *path, uint64_t want, char **record)
{
    size_t n;
    char *b = cli_read_text_file(path, &n), *nl;
    unsigned long long got;
    *record = NULL;
    if (!b) return 0;
    nl = strchr(b, '\n');
    if (!nl || sscanf(b, "stamp %llx", &got) != 1 || got != (unsigned long long)want) { free(b); return 0; }
    *record = (char *)malloc(strlen(nl + 1) + 1);
    if (*record) strcpy(*record, nl + 1);
    free(b);
    return *record != NULL;
}

static int build_save_stamp(const char *path, uint64_t stamp, const char *record)
{
    char *b;
    size_t n = strlen(record) + 64;
    char err[256];
    int r;
    b = (char *)malloc(n);
    if (!b) return -1;
    snprintf(b, n, "stamp %016llx\n%s", (unsigned long long)stamp, record);
    r = cli_write_atomic(path, b, strlen(b), err, sizeof err);
    free(b);
    return r;
}

/* Split the extra options into argv words (spaces). */
static size_t build_split(char *s, char **w, size_t max)
{
    size_t n = 0;
    char *t = strtok(s, " ");
    while (t && n < max) { w[n++] = t; t = strtok(NULL, " "); }
    return n;
}

/* Harvest one batch from mdir/.run: each success moves into mdir with its stamp; failures get
   their error. batch[i] indexes S. */
static void build_harvest(const char *mdir, const char *run, build_subj *S, const size_t *batch, size_t nb, int rc)
{
    char path[4400], dst[4400], qcp[4400];
    size_t i, tn;
    rj_val qc;
    char *txt;
    const rj_val *subs;
    cli_join(qcp, sizeof qcp, run, "qc", ".json");
    txt = cli_read_text_file(qcp, &tn);
    if (!txt || rj_parse(&qc, txt, tn)) {
        /* no readable qc.json: a subject whose mesh was written is taken with a minimal record */
        if (txt) cli_progress("ssm build: %s: not valid JSON; subjects with a written mesh are kept without their QC record\n", qcp);
        for (i = 0; i < nb; i++) {
            build_subj *b = &S[batch[i]];
            char rec[1400];
            cli_join(path, sizeof path, run, b->name, ".vtk");
            cli_join(dst, sizeof dst, mdir, b->name, ".vtk");
            if (!txt || rename(path, dst) != 0) {
                snprintf(b->error, sizeof b->error, "ssm correspond did not finish (exit %d; see its messages above)", rc);
                continue;
            }
            snprintf(rec, sizeof rec, "{\"name\": \"%.200s\", \"output\": \"%.200s.vtk\", \"qc\": \"ssm correspond's qc.json was not valid JSON\", \"error\": null}",
                     b->name, b->name);
            b->record = (char *)malloc(strlen(rec) + 1);
            if (!b->record) { snprintf(b->error, sizeof b->error, "out of memory"); continue; }
            strcpy(b->record, rec);
            b->ok = 1;
            cli_join(path, sizeof path, mdir, ".stamps", "");
            cli_join(dst, sizeof dst, path, b->name, ".stamp");
            if (build_save_stamp(dst, b->stamp, b->record)) cli_progress("ssm build: %s: cannot write (the subject will be redone)\n", dst);
        }
        free(txt);
        remove(qcp);
        return;
    }
    subs = rj_get(&qc, "subjects");
    for (i = 0; i < nb; i++) {
        build_subj *b = &S[batch[i]];
        size_t j;
        const rj_val *rec = NULL;
        for (j = 0; subs && subs->type == RJ_ARR && j < subs->n; j++) {
            const char *in = rj_str(rj_get(&subs->kids[j], "input"));
            if (in && !strcmp(in, b->input)) { rec = &subs->kids[j]; break; }
        }
        cli_join(dst, sizeof dst, mdir, b->name, ".vtk");
        if (!rec) { snprintf(b->error, sizeof b->error, "no record in %.200s", qcp); remove(dst); continue; }
        if (rj_get(rec, "error") && rj_get(rec, "error")->type == RJ_STR) {
            snprintf(b->error, sizeof b->error, "%s", rj_str(rj_get(rec, "error")));
            remove(dst);
            continue;
        }
        cli_join(path, sizeof path, run, b->name, ".vtk");
        if (rename(path, dst) != 0) { snprintf(b->error, sizeof b->error, "no output mesh"); remove(dst); continue; }
        b->record = (char *)malloc(rec->src_len + 1);
        if (!b->record) { snprintf(b->error, sizeof b->error, "out of memory"); continue; }
        memcpy(b->record, rec->src, rec->src_len); b->record[rec->src_len] = 0;
        b->ok = 1;
        cli_join(path, sizeof path, mdir, ".stamps", "");
        cli_join(dst, sizeof dst, path, b->name, ".stamp");
        if (build_save_stamp(dst, b->stamp, b->record)) cli_progress("ssm build: %s: cannot write (the subject will be redone)\n", dst);
    }
    rj_free(&qc);
    free(txt);
    remove(qcp);
}

/* Progress of a method's correspondence: a bar on a terminal, plain lines otherwise. */
static void build_bar(const char *method, size_t done, size_t total, size_t failed, double elapsed, int tty)
{
    double eta = done ? elapsed / (double)done * (double)(total - done) : NAN;
    char e[32];
    if (isfinite(eta)) snprintf(e, sizeof e, "ETA %.0f s", eta); else snprintf(e, sizeof e, "ETA -");
    if (tty) {
        char bar[31];
        size_t i, w = total ? 30 * done / total : 30;
        for (i = 0; i < 30; i++) bar[i] = i < w ? '#' : '.';
        bar[30] = 0;
        fprintf(stderr, "\rssm build: %-7s [%s] %lu/%lu subjects, %lu failed, %.0f s, %s   %s", method, bar, (unsigned long)done,
                (unsigned long)total, (unsigned long)failed, elapsed, e, done == total ? "\n" : "");
        fflush(stderr);
    } else {
        cli_progress("ssm build: %s: %lu/%lu subjects done, %lu failed, %.0f s, %s\n", method, (unsigned long)done,
                     (unsigned long)total, (unsigned long)failed, elapsed, e);
    }
}

/* Correspond the pending subjects of one method, in batches of max(4 jobs, 8) through mdir/.run
   (an interrupted run keeps every finished batch; each batch builds the template again, under a
   second). */
static int build_correspond(const build_opts *o, const char *method, const char *mdir, const char *tmpl, build_subj *S, size_t K,
                            const char *extra)
{
    char run[4200], path[4400], qcp[4400], jobs[32], gw[32], ebuf[1024], *words[32];
    char **av = (char **)calloc(K + 48, sizeof(char *));
    size_t *batch = (size_t *)malloc(sizeof(size_t) * (K ? K : 1));
    size_t k, na0 = 0, npend = 0, nw, done = 0, failed = 0, bs, next = 0;
    size_t njobs = o->jobs ? o->jobs : 1;
    int tty = isatty(2) && !cli_quiet, quiet0 = cli_quiet;
    double t0 = cli_now();
    if (!av || !batch) { free(av); free(batch); return -1; }
    for (k = 0; k < K; k++) npend += !S[k].resumed;
    if (!npend) { free(av); free(batch); return 0; }
    cli_join(run, sizeof run, mdir, ".run", "");
    if (cli_mkdirs(run)) { free(av); free(batch); return -1; }
    cli_join(qcp, sizeof qcp, run, "qc", ".json");
    snprintf(jobs, sizeof jobs, "%lu", (unsigned long)njobs);
    snprintf(gw, sizeof gw, "%lu", (unsigned long)o->groupwise);
    av[na0++] = (char *)"--method"; av[na0++] = (char *)method;
    av[na0++] = (char *)"--template"; av[na0++] = (char *)tmpl;
    if (build_has_groupwise(method)) { av[na0++] = (char *)"--groupwise"; av[na0++] = gw; }
    av[na0++] = (char *)"--jobs"; av[na0++] = jobs;
    av[na0++] = (char *)"--out"; av[na0++] = run;
    snprintf(ebuf, sizeof ebuf, "%s", extra ? extra : "");
    nw = build_split(ebuf, words, 32);
    for (k = 0; k < nw; k++) av[na0++] = words[k];
    bs = 4 * njobs > 8 ? 4 * njobs : 8;
    if (o->groupwise && build_has_groupwise(method)) bs = K;   /* the rounds need every subject in one call */
    if (tty) build_bar(method, 0, npend, 0, 0, tty);
    while (done < npend) {
        size_t na = na0, nb = 0, i;
        int rc;
        for (; next < K && nb < bs; next++) {
            if (S[next].resumed) continue;
            batch[nb++] = next;
            av[na++] = (char *)S[next].input;
            cli_join(path, sizeof path, run, S[next].name, ".vtk");
            remove(path);
        }
        remove(qcp);
        if (tty) cli_quiet = 1;   /* the bar instead of correspond's per-subject lines; errors still print */
        rc = build_correspond_cmd((int)na, av);
        cli_quiet = quiet0;
        build_harvest(mdir, run, S, batch, nb, rc);
        for (i = 0; i < nb; i++) failed += !S[batch[i]].ok;
        done += nb;
        build_bar(method, done, npend, failed, cli_now() - t0, tty);
    }
    free(av); free(batch);
    cli_join(path, sizeof path, run, ".nicp_work", "");
    rmdir(path);
    rmdir(run);
    return 0;
}

/* DIR/<method>/qc.json: the build's header and every subject's record in input order. */
static int build_write_qc(const char *mdir, const char *method, const char *tmpl, const char *extra, const build_subj *S, size_t K,
                          const rep_method *rm, size_t gwr)
{
    char path[4400], tmp[4500];
    FILE *f;
    size_t k, first = 1;
    int ok;
    cli_join(path, sizeof path, mdir, "qc", ".json");
    snprintf(tmp, sizeof tmp, "%s.tmp", path);
    f = fopen(tmp, "w");
    if (!f) return -1;
    fprintf(f, "{\n  \"method\": "); cli_json_string(f, method);
    fprintf(f, ",\n  \"template\": "); cli_json_string(f, tmpl);
    fprintf(f, ",\n  \"build\": {\"pairwise\": %s, \"groupwise\": %lu, \"options\": ", gwr ? "false" : "true", (unsigned long)gwr);
    cli_json_string(f, extra ? extra : "");
    fprintf(f, ", \"resumed\": %lu},\n  \"subjects\": [\n", (unsigned long)rm->n_resumed);
    for (k = 0; k < K; k++) {
        fprintf(f, "    ");
        if (S[k].ok && S[k].record) {
            /* the correspond record, plus the build's fields in front */
            const char *r = S[k].record;
            while (*r == ' ' || *r == '\n') r++;
            fprintf(f, "{\"resumed\": %s, \"excluded\": %s, \"build_flags\": ", S[k].resumed ? "true" : "false", S[k].excluded ? "true" : "false");
            cli_json_string(f, rm->subj[k].flags);
            fprintf(f, ", %s", r + 1);
        } else {
            fprintf(f, "{\"input\": "); cli_json_string(f, S[k].input);
            fprintf(f, ", \"name\": "); cli_json_string(f, S[k].name);
            fprintf(f, ", \"error\": "); cli_json_string(f, S[k].error[0] ? S[k].error : "failed");
            fprintf(f, "}");
        }
        fprintf(f, "%s\n", k + 1 < K ? "," : "");
    }
    /* the manifest ssm eval DIR reads: the meshes of the model (corresponded, not excluded) */
    fprintf(f, "  ],\n  \"files\": [");
    for (k = 0, first = 1; k < K; k++)
        if (S[k].ok && !S[k].excluded) { char fn[160]; snprintf(fn, sizeof fn, "%s.vtk", S[k].name); fprintf(f, "%s", first ? "" : ", "); cli_json_string(f, fn); first = 0; }
    first = 1;
    fprintf(f, "],\n  \"failures\": %lu,\n  \"flagged\": [", (unsigned long)rm->n_failed);
    for (k = 0; k < K; k++)
        if (rm->subj[k].ok && rm->subj[k].flags[0]) { fprintf(f, "%s", first ? "" : ", "); cli_json_string(f, S[k].name); first = 0; }
    fprintf(f, "]\n}\n");
    ok = !ferror(f);
    if (fclose(f) != 0) ok = 0;
    if (!ok || rename(tmp, path) != 0) { remove(tmp); return -1; }
    return 0;
}

/* Population outliers of the placement: a subject whose chamfer distance after placement, mean
   distance or extra turn of the curvature search is beyond median + 5 MAD-sd and twice the
   median (on the demo's beans a turn of 23 deg against a median of 3.5 was the one subject with
   a 6 mm correspondence error, which no surface distance shows). */
static void build_outliers(rep_method *rm, const build_subj *S, size_t K)
{
    static const char *keys[3] = {"placement_chamfer_mm", "mean_distance_mm", "placement_turn_deg"};
    static const char *units[3] = {"mm", "mm", "deg"};
    double *v = (double *)malloc(sizeof(double) * (K ? K : 1)), *dev = (double *)malloc(sizeof(double) * (K ? K : 1));
    size_t k, n, q;
    if (!v || !dev) { free(v); free(dev); return; }
    for (q = 0; q < 3; q++) {
        double med, mad;
        for (k = 0, n = 0; k < K; k++) if (rm->subj[k].ok) {
            rj_val r;
            if (S[k].record && rj_parse(&r, S[k].record, strlen(S[k].record)) == 0) {
                double x = rj_num(rj_get(&r, keys[q]), NAN);
                if (isfinite(x)) v[n++] = x;
                rj_free(&r);
            }
        }
        if (n < 5) continue;
        med = build_median(v, n);
        for (k = 0; k < n; k++) dev[k] = fabs(v[k] - med);
        mad = 1.4826 * build_median(dev, n);
        for (k = 0; k < K; k++) if (rm->subj[k].ok && S[k].record) {
            rj_val r;
            if (rj_parse(&r, S[k].record, strlen(S[k].record)) == 0) {
                double x = rj_num(rj_get(&r, keys[q]), NAN);
                if (isfinite(x) && x > med + 5 * mad && x > 2 * med) {
                    char msg[160];
                    snprintf(msg, sizeof msg, "%s %.3g %s: population outlier (median %.3g)", keys[q], x, units[q], med);
                    build_append(rm->subj[k].flags, sizeof rm->subj[k].flags, msg);
                }
                rj_free(&r);
            }
        }
    }
    free(v); free(dev);
}

/* --augment ccbd --count N: `ssm augment` on the corresponded subjects that are in the model
   (after exclusion) into DIR/<method>/augment/, then the evaluation with the artificial shapes
   in every training set but never left out or sampled against (ssm_eval_params.n_train_only;
   an artificial shape is left out with the real one it was made from). Redone every run (the
   same seed gives the same bytes). */
static void build_augment(const build_opts *o, rep_method *rm, const char *mdir, const build_subj *S, const double *X,
                          const int *use, size_t K, size_t N)
{
    char adir[4400], cnt[32], err[512], **paths = NULL, **srcs = NULL;
    char **av = (char **)calloc(K + 16, sizeof(char *)), **mesh = (char **)calloc(K, sizeof(char *));
    size_t k, na = 0, n = 0, i, nk = 0, *src = NULL, *row = (size_t *)malloc(sizeof(size_t) * (K ? K : 1));
    double *XA = NULL;
    int rc;
    if (!av || !mesh || !row) goto done;
    cli_join(adir, sizeof adir, mdir, "augment", "");
    snprintf(cnt, sizeof cnt, "%lu", (unsigned long)o->augment_count);
    av[na++] = (char *)"--method"; av[na++] = (char *)o->augment;
    av[na++] = (char *)"--count"; av[na++] = cnt;
    av[na++] = (char *)"--seed"; av[na++] = (char *)"0";
    av[na++] = (char *)"--out"; av[na++] = adir;
    for (k = 0; k < K; k++) {
        row[k] = (size_t)-1;
        if (!use[k]) continue;
        mesh[k] = (char *)malloc(4400);
        if (!mesh[k]) goto done;
        cli_join(mesh[k], 4400, mdir, S[k].name, ".vtk");
        av[na++] = mesh[k];
        row[k] = nk++;
    }
    cli_progress("ssm build: %s: ssm augment --method %s --count %lu --out %s (%lu subjects)\n", rm->name, o->augment,
                 (unsigned long)o->augment_count, adir, (unsigned long)nk);
    rc = cmd_augment((int)na, av);
    if (rc != CLI_OK || cli_augment_files(adir, &paths, &srcs, &n) || !n) { fprintf(stderr, "ssm build: %s: augmentation failed\n", rm->name); goto done; }
    XA = (double *)malloc(sizeof(double) * 3 * N * n);
    src = (size_t *)malloc(sizeof(size_t) * n);
    if (!XA || !src) goto done;
    for (i = 0; i < n; i++) {
        sio_mesh m;
        sio_error e;
        memset(&m, 0, sizeof m);
        src[i] = (size_t)-1;
        for (k = 0; k < K; k++) if (mesh[k] && srcs[i] && !strcmp(srcs[i], mesh[k])) src[i] = row[k];
        if (sio_read_mesh_file(&m, paths[i], &e) != SIO_OK || m.nv != N) {
            fprintf(stderr, "ssm build: %s: %s: not a shape of the model\n", rm->name, paths[i]);
            sio_mesh_free(&m);
            goto done;
        }
        memcpy(XA + 3 * N * i, m.v, sizeof(double) * 3 * N);
        sio_mesh_free(&m);
    }
    cli_progress("ssm build: %s: evaluation with %lu artificial shapes\n", rm->name, (unsigned long)n);
    if (rep_eval_augmented(&rm->aug, X, use, K, N, XA, n, src, o->samples, err, sizeof err)) fprintf(stderr, "ssm build: %s: %s\n", rm->name, err);
    else { rm->has_aug = 1; snprintf(rm->aug_label, sizeof rm->aug_label, "+ %lu %s", (unsigned long)n, o->augment); }
done:
    for (k = 0; mesh && k < K; k++) free(mesh[k]);
    cli_augment_files_free(paths, n);
    cli_augment_files_free(srcs, n);
    free(av); free(mesh); free(row); free(XA); free(src);
}

/* ---- one method: named steps of build_method ---------------------------------------------- */

/* The template: --template, else the first input that is not empty; *tk its input index. */
static void build_template(const build_opts *o, char *tmpl, size_t n, size_t *tk)
{
    size_t K = o->n_inputs, k;
    if (o->tmpl) snprintf(tmpl, n, "%s", o->tmpl);
    else {
        for (k = 0; k < K && build_file_size(o->inputs[k]) <= 0; k++) {}
        snprintf(tmpl, n, "%s", k < K ? o->inputs[k] : o->inputs[0]);
    }
    *tk = 0;
    for (k = 0; k < K; k++) if (!strcmp(o->inputs[k], tmpl)) *tk = k;
}

/* Each subject's stamp (method, options, template and its input hashed); a subject whose stamp
   file matches and whose mesh exists is resumed with its qc record. */
static void build_resume(const build_opts *o, const char *method, const char *mdir, const char *sdir,
                         const char *tmpl, build_subj *S, rep_method *rm)
{
    char path[4400], opt[2048];
    size_t K = o->n_inputs, k;
    uint64_t base;
    size_t gwr = build_has_groupwise(method) ? o->groupwise : 0;
    snprintf(opt, sizeof opt, "build v1; method %s; groupwise %lu; options %s", method, (unsigned long)gwr, o->extra ? o->extra : "");
    base = build_hash_str(1469598103934665603ull, opt);
    base = build_hash_file(base, tmpl);
    if (gwr) for (k = 0; k < K; k++) base = build_hash_file(base, o->inputs[k]);   /* each result depends on every input */
    for (k = 0; k < K; k++) {
        size_t e;
        S[k].input = o->inputs[k];
        cli_basename_noext(S[k].name, sizeof S[k].name, o->inputs[k]);
        S[k].stamp = build_hash_file(base, o->inputs[k]);
        for (e = 0; e < o->n_exclude; e++) if (!strcmp(o->exclude[e], S[k].name)) S[k].excluded = 1;
        cli_join(path, sizeof path, sdir, S[k].name, ".stamp");
        if (build_load_stamp(path, S[k].stamp, &S[k].record)) {
            char mesh[4400];
            cli_join(mesh, sizeof mesh, mdir, S[k].name, ".vtk");
            if (build_file_exists(mesh)) { S[k].resumed = S[k].ok = 1; rm->n_resumed++; }
            else { free(S[k].record); S[k].record = NULL; }
        }
    }
    if (gwr && rm->n_resumed < K) {   /* groupwise: all of them or none */
        for (k = 0; k < K; k++) { S[k].resumed = S[k].ok = 0; free(S[k].record); S[k].record = NULL; }
        rm->n_resumed = 0;
    }
}

/* The corresponded meshes, one connectivity. */
typedef struct build_meshes {
    double *X;                 /* 3 N per subject, K subjects */
    uint32_t *tris;            /* 3 nt */
    size_t N, nt;
} build_meshes;

/* Subject k's report entry from its qc record, and its mesh into M (the first mesh read sets N
   and the connectivity; another vertex count fails that subject). -1: out of memory. */
static int build_collect_one(build_subj *Sk, rep_subject *s, const char *mdir, build_meshes *M, size_t k, size_t K)
{
    char path[4400];
    sio_mesh m;
    sio_error e;
    snprintf(s->name, sizeof s->name, "%s", Sk->name);
    snprintf(s->input, sizeof s->input, "%s", Sk->input);
    s->excluded = Sk->excluded; s->resumed = Sk->resumed;
    s->mean_mm = s->max_mm = s->seconds = s->corr_mm = NAN;
    if (!Sk->ok || !Sk->record) return 0;
    {
        rj_val r;
        if (rj_parse(&r, Sk->record, strlen(Sk->record)) == 0) {
            s->mean_mm = rj_num(rj_get(&r, "mean_distance_mm"), NAN);
            s->max_mm = rj_num(rj_get(&r, "max_distance_mm"), NAN);
            s->seconds = rj_num(rj_get(&r, "seconds"), NAN);
            build_flags(&r, s->flags, sizeof s->flags);
            rj_free(&r);
        }
    }
    memset(&m, 0, sizeof m);
    cli_join(path, sizeof path, mdir, Sk->name, ".vtk");
    if (sio_read_mesh_file(&m, path, &e) != SIO_OK) { Sk->ok = 0; snprintf(Sk->error, sizeof Sk->error, "%.100s: %.140s", Sk->name, e.msg); }
    else if (M->X && m.nv != M->N) { Sk->ok = 0; snprintf(Sk->error, sizeof Sk->error, "%lu vertices, the others %lu", (unsigned long)m.nv, (unsigned long)M->N); }
    else {
        if (!M->X) {
            M->N = m.nv; M->nt = m.nt;
            M->X = (double *)malloc(sizeof(double) * 3 * M->N * K);
            M->tris = (uint32_t *)malloc(sizeof(uint32_t) * 3 * (M->nt ? M->nt : 1));
            if (!M->X || !M->tris) { sio_mesh_free(&m); return -1; }
            memcpy(M->tris, m.t, sizeof(uint32_t) * 3 * M->nt);
        }
        memcpy(M->X + 3 * M->N * k, m.v, sizeof(double) * 3 * M->N);
    }
    sio_mesh_free(&m);
    return 0;
}

/* Every subject into the report and M; ok[k]: corresponded, ok_after[k]: and not excluded. */
static int build_collect(rep_method *rm, build_subj *S, size_t K, const char *mdir, build_meshes *M, int *ok, int *ok_after)
{
    size_t k;
    for (k = 0; k < K; k++) {
        rep_subject *s = &rm->subj[k];
        if (build_collect_one(&S[k], s, mdir, M, k, K)) return -1;
        s->ok = ok[k] = S[k].ok;
        ok_after[k] = S[k].ok && !S[k].excluded;
        if (!s->ok) snprintf(s->error, sizeof s->error, "%s", S[k].error[0] ? S[k].error : "failed");
        if (s->ok) rm->n_ok++; else rm->n_failed++;
    }
    return 0;
}

/* Outlier flags, with a picture of each flagged subject. */
static void build_flag(rep_method *rm, const build_subj *S, size_t K, const char *method, const build_meshes *M)
{
    size_t k;
    build_outliers(rm, S, K);
    for (k = 0; k < K; k++) if (rm->subj[k].ok && rm->subj[k].flags[0]) {
        rm->n_flagged++;
        rm->subj[k].picture = rep_picture(M->X + 3 * M->N * k, M->N, M->tris, M->nt, NULL, 0, 1, 150, 130, 0);
        cli_progress("ssm build: %s: flagged %s: %s\n", method, S[k].name, rm->subj[k].flags);
    }
}

/* With a known truth (ssm demo): per-subject correspondence error, its mean and maximum, and
   the naive baseline's mean. */
static void build_truth_error(const build_opts *o, rep_method *rm, const char *method, const build_meshes *M, const int *ok,
                              size_t K, size_t tk)
{
    double *corr, naive = NAN;
    size_t k;
    if (!o->truth || !M->X || !ok[tk]) return;
    corr = (double *)malloc(sizeof(double) * K);
    if (!corr) return;
    for (k = 0; k < K; k++) corr[k] = NAN;
    if (o->truth->fn(o->truth->user, method, M->X, ok, K, M->N, tk, corr, &naive) == 0) {
        double *v = (double *)malloc(sizeof(double) * K), sum = 0;
        size_t n = 0;
        for (k = 0; k < K; k++) { rm->subj[k].corr_mm = corr[k]; if (isfinite(corr[k]) && v) { v[n++] = corr[k]; sum += corr[k]; } }
        if (n && v) {
            rm->corr_mean = sum / (double)n;
            build_median(v, n);   /* sorts */
            rm->corr_max = v[n - 1];
        }
        rm->naive_mean = naive;
        free(v);
    }
    free(corr);
}

/* The model of every corresponded subject, then (with --exclude) without the excluded ones. */
static void build_models(const build_opts *o, rep_method *rm, const char *method, const char *mdir, const build_subj *S,
                         const build_meshes *M, int *ok, int *ok_after, size_t K)
{
    char err[512];
    int has_after = 0;
    size_t k;
    const char **names;
    for (k = 0; k < K; k++) if (ok[k] && !ok_after[k]) has_after = 1;
    if (M->X) cli_progress("ssm build: %s: model and evaluation of %lu subjects\n", method, (unsigned long)rm->n_ok);
    names = (const char **)malloc(sizeof(char *) * (K ? K : 1));
    if (names) for (k = 0; k < K; k++) names[k] = S[k].name;
    if (!M->X || rep_model_eval(&rm->all, has_after ? NULL : &rm->pics, mdir, M->X, ok, K, M->N, M->tris, M->nt, o->samples,
                                names, err, sizeof err)) {
        fprintf(stderr, "ssm build: %s: %s\n", method, M->X ? err : "no subject corresponded");
    }
    if (M->X && has_after) {
        char adir[4400];
        cli_join(adir, sizeof adir, mdir, "after_exclusion", "");
        cli_mkdirs(adir);
        cli_progress("ssm build: %s: model and evaluation without the excluded subjects\n", method);
        if (rep_model_eval(&rm->after, &rm->pics, adir, M->X, ok_after, K, M->N, M->tris, M->nt, o->samples, NULL, err, sizeof err))
            fprintf(stderr, "ssm build: %s (after exclusion): %s\n", method, err);
        else rm->has_after = 1;
    }
    free(names);
}

/* "[i/n] method done: ..." with the elapsed time and, before the last method, an ETA. */
static void build_report_done(const build_opts *o, const rep_method *rm, const char *method, size_t mi, double t_start)
{
    size_t K = o->n_inputs;
    double el = cli_now() - t_start, per = el / (double)(mi + 1);
    cli_progress("ssm build: [%lu/%lu] %s done: %lu/%lu corresponded (%lu resumed), %lu failed, %lu flagged; %.1f s, elapsed %.0f s%s",
                 (unsigned long)(mi + 1), (unsigned long)o->n_methods, method, (unsigned long)rm->n_ok, (unsigned long)K,
                 (unsigned long)rm->n_resumed, (unsigned long)rm->n_failed, (unsigned long)rm->n_flagged, rm->seconds, el,
                 mi + 1 < o->n_methods ? "" : "\n");
    if (mi + 1 < o->n_methods) cli_progress(", ETA %.0f s\n", per * (double)(o->n_methods - mi - 1));
}

/* One method: template, resume stamps, correspondence, collection, flags, truth, models,
   augmentation, qc.json. */
static int build_method(const build_opts *o, const char *method, rep_method *rm, double t_start, size_t mi)
{
    char mdir[4200], sdir[4300], tmpl[1024];
    size_t K = o->n_inputs, k, tk = 0;
    build_subj *S = (build_subj *)calloc(K, sizeof *S);
    build_meshes M;
    double t0 = cli_now();
    int *ok = NULL, *ok_after = NULL, rc = 0;
    memset(&M, 0, sizeof M);
    memset(rm, 0, sizeof *rm);
    rm->corr_mean = rm->corr_max = rm->naive_mean = NAN;
    snprintf(rm->name, sizeof rm->name, "%s", method);
    rm->K = K;
    rm->subj = (rep_subject *)calloc(K, sizeof *rm->subj);
    if (!S || !rm->subj) { free(S); return -1; }
    if (cli_join(mdir, sizeof mdir, o->out, method, "") || cli_join(sdir, sizeof sdir, mdir, ".stamps", "") || cli_mkdirs(sdir)) {
        fprintf(stderr, "ssm build: %s: cannot create directory\n", mdir); free(S); return -1;
    }
    build_template(o, tmpl, sizeof tmpl, &tk);
    snprintf(rm->tmpl, sizeof rm->tmpl, "%s", tmpl);
    build_resume(o, method, mdir, sdir, tmpl, S, rm);
    cli_progress("ssm build: [%lu/%lu] %s: %lu subjects, %lu done before with the same inputs and options, %lu to correspond (template %s)\n",
                 (unsigned long)(mi + 1), (unsigned long)o->n_methods, method, (unsigned long)K, (unsigned long)rm->n_resumed,
                 (unsigned long)(K - rm->n_resumed), tmpl);
    if (build_correspond(o, method, mdir, tmpl, S, K, o->extra)) { fprintf(stderr, "ssm build: %s: cannot run the correspondence\n", method); rc = -1; goto done; }
    ok = (int *)calloc(K, sizeof *ok);
    ok_after = (int *)calloc(K, sizeof *ok_after);
    if (!ok || !ok_after || build_collect(rm, S, K, mdir, &M, ok, ok_after)) { rc = -1; goto done; }
    build_flag(rm, S, K, method, &M);
    build_truth_error(o, rm, method, &M, ok, K, tk);
    build_models(o, rm, method, mdir, S, &M, ok, ok_after, K);
    if (M.X && o->augment && o->augment_count) build_augment(o, rm, mdir, S, M.X, ok_after, K, M.N);
    if (build_write_qc(mdir, method, tmpl, o->extra, S, K, rm, build_has_groupwise(method) ? o->groupwise : 0)) fprintf(stderr, "ssm build: %s/qc.json: cannot write\n", mdir);
    rm->seconds = cli_now() - t0;
    build_report_done(o, rm, method, mi, t_start);
done:
    for (k = 0; k < K; k++) free(S[k].record);
    free(S); free(M.X); free(M.tris); free(ok); free(ok_after);
    return rc;
}

void build_summary_free(rep_build *b)
{
    size_t i, k;
    for (i = 0; b->m && i < b->n_methods; i++) {
        rep_method *m = &b->m[i];
        for (k = 0; m->subj && k < m->K; k++) free(m->subj[k].picture);
        free(m->subj);
        rep_eval_free(&m->all); rep_eval_free(&m->after); rep_eval_free(&m->aug); rep_pics_free(&m->pics);
    }
    free(b->m);
    memset(b, 0, sizeof *b);
}

int build_run(const build_opts *o, rep_build *b)
{
    char path[4200], err[512];
    size_t i, k, j, failed = 0;
    double t0 = cli_now();
    int rc = CLI_OK;
    memset(b, 0, sizeof *b);
    b->title = o->title ? o->title : "ssm build report";
    b->out_dir = o->out;
    b->command = o->command ? o->command : "";
    for (k = 0; k < o->n_inputs; k++)   /* outputs are named after inputs: names must differ */
        for (j = 0; j < k; j++) {
            char a[256], c[256];
            cli_basename_noext(a, sizeof a, o->inputs[k]); cli_basename_noext(c, sizeof c, o->inputs[j]);
            if (!strcmp(a, c)) { fprintf(stderr, "ssm build: %s and %s have the same name '%s'\n", o->inputs[j], o->inputs[k], a); return CLI_EUSAGE; }
        }
    for (i = 0; i < o->n_exclude; i++) {
        int found = 0;
        for (k = 0; k < o->n_inputs && !found; k++) { char a[256]; cli_basename_noext(a, sizeof a, o->inputs[k]); found = !strcmp(a, o->exclude[i]); }
        if (!found) { fprintf(stderr, "ssm build: --exclude %s: no input has that name\n", o->exclude[i]); return CLI_EUSAGE; }
        snprintf(b->excluded + strlen(b->excluded), sizeof b->excluded - strlen(b->excluded), "%s%s", i ? ", " : "", o->exclude[i]);
    }
    if (cli_mkdirs(o->out)) { fprintf(stderr, "ssm build: %s: cannot create directory\n", o->out); return CLI_EFAIL; }
    b->m = (rep_method *)calloc(o->n_methods, sizeof *b->m);
    if (!b->m) return CLI_EFAIL;
    b->n_methods = o->n_methods;
    for (i = 0; i < o->n_methods; i++) {
        if (build_method(o, o->methods[i], &b->m[i], t0, i)) rc = CLI_EFAIL;
        failed += b->m[i].n_failed;
    }
    b->seconds = cli_now() - t0;
    cli_join(path, sizeof path, o->out, "metrics", ".json");
    if (rep_write_metrics(path, b, err, sizeof err)) { fprintf(stderr, "ssm build: %s\n", err); rc = CLI_EFAIL; }
    cli_join(path, sizeof path, o->out, "report", ".html");
    if (rep_write_html(path, b, err, sizeof err)) { fprintf(stderr, "ssm build: %s\n", err); rc = CLI_EFAIL; }
    if (failed) { fprintf(stderr, "ssm build: %lu subject(s) failed (see DIR/<method>/qc.json); the others are in the model\n", (unsigned long)failed); rc = CLI_EFAIL; }
    return rc;
}

static void build_print_table(FILE *f, const rep_build *b)
{
    size_t i;
    int gt = 0;
    for (i = 0; i < b->n_methods; i++) gt |= isfinite(b->m[i].corr_mean);
    fprintf(f, "%-8s %5s %5s %6s %7s %6s %10s %10s%s\n", "method", "K", "ok", "failed", "flagged", "modes", "G(M) mm", "S(M) mm",
            gt ? "  corr. err mm (naive ref)" : "");
    for (i = 0; i < b->n_methods; i++) {
        const rep_method *m = &b->m[i];
        const rep_eval *e = m->has_after ? &m->after : &m->all;
        size_t j = e->nm < 5 ? e->nm : 5;
        fprintf(f, "%-8s %5lu %5lu %6lu %7lu", m->name, (unsigned long)m->K, (unsigned long)m->n_ok, (unsigned long)m->n_failed,
                (unsigned long)m->n_flagged);
        if (j) fprintf(f, " %6lu %10.4g %10.4g", (unsigned long)e->n_modes_model, e->gen[j - 1], e->spec[j - 1]);
        else fprintf(f, " %6s %10s %10s", "-", "-", "-");
        if (gt && isfinite(m->corr_mean)) fprintf(f, "  %.3f (%.3f)", m->corr_mean, m->naive_mean);
        fprintf(f, "\n");
    }
    if (b->n_methods) fprintf(f, "(G, S: mean per-vertex distance at M = min(K-1, 5)%s)\n", b->excluded[0] ? ", after exclusion" : "");
    {   /* the flagged subjects not yet excluded, once each */
        size_t k, j, n = 0;
        for (i = 0; i < b->n_methods; i++)
            for (k = 0; k < b->m[i].K; k++) {
                const rep_subject *s = &b->m[i].subj[k];
                int seen = 0;
                if (!s->ok || !s->flags[0] || s->excluded) continue;
                for (j = 0; j < i && !seen; j++) {
                    size_t q;
                    for (q = 0; q < b->m[j].K; q++)
                        if (b->m[j].subj[q].ok && b->m[j].subj[q].flags[0] && !b->m[j].subj[q].excluded && !strcmp(b->m[j].subj[q].name, s->name)) seen = 1;
                }
                for (j = 0; j < k && !seen; j++)
                    if (b->m[i].subj[j].ok && b->m[i].subj[j].flags[0] && !b->m[i].subj[j].excluded && !strcmp(b->m[i].subj[j].name, s->name)) seen = 1;
                if (seen) continue;
                fprintf(f, "%s --exclude %s", n ? "" : "flagged (see the report's QC tables; the same command with these options shows the model without them):\n ", s->name);
                n++;
            }
        if (n) fprintf(f, "\n");
    }
}

void build_print_summary(FILE *f, const rep_build *b);
void build_print_summary(FILE *f, const rep_build *b) { build_print_table(f, b); }

static void build_usage(FILE *f)
{
    size_t i;
    fprintf(f,
        "usage: ssm build [--method NAME]... [--jobs N] [--exclude NAME]... [--template PATH] [--samples N]\n"
        "                 [--correspond-options \"OPTS\"] [--groupwise N] [--title TEXT] [--augment ccbd|nrm --count N]\n"
        "                 --out DIR INPUT...\n"
        "  From label volumes or meshes to a model and a report, in one run:\n"
        "    DIR/<method>/<name>.vtk   corresponded meshes (one connectivity), qc.json (per subject)\n"
        "    DIR/<method>/model.ssm    the model (similarity GPA + PCA, 98%% of the variance)\n"
        "    DIR/<method>/mean.vtk, mode<m>_minus3.vtk, mode<m>_plus3.vtk   per-vertex variance scalars\n"
        "    DIR/<method>/maps/<name>.vtk   each subject with point arrays variance and deviation_mm (from the mean)\n"
        "    DIR/<method>/after_exclusion/   the same without the --exclude subjects\n"
        "    DIR/metrics.json          C(M), G(M), S(M) with sd, per method; per-subject status\n"
        "    DIR/report.html           self-contained: plots, tables, QC table, pictures\n"
        "  --method NAME   correspondence method, repeatable or comma-separated; 'all' = every available:\n");
    for (i = 0; i < BUILD_NMETHODS; i++)
        fprintf(f, "                    %-8s %s%s%s\n", build_methods[i].name, build_methods[i].available ? "" : "not available yet: ",
                build_methods[i].note, "");
    fprintf(f,
        "                  default: gadsm for label volumes, nicp for meshes\n"
        "  --jobs N        worker processes for the correspondence (default 1)\n"
        "  --exclude NAME  leave the subject NAME (input base name) out of the model; repeatable. The report\n"
        "                  shows the model before and after; corresponded subjects are not redone\n"
        "  --template PATH the template of every method (default: the first non-empty input)\n"
        "  --samples N     specificity samples (default 1000)\n"
        "  --correspond-options \"OPTS\"   passed to every `ssm correspond` (e.g. \"--placement similarity\")\n"
        "  --augment ccbd|nrm --count N   N artificial shapes (ssm augment, seed 0) from the subjects in the model;\n"
        "                  the report adds the evaluation with them in every training set (%s)\n"
        "  --title TEXT    the report's title\n"
        "  --groupwise N   template re-estimation rounds (ssm correspond --groupwise; gadsm, nicp, naive),\n"
        "                  default 0: pairwise to the template. With N > 0 every subject depends on every\n"
        "                  input: a run is resumed only when nothing changed, else every subject is redone\n"
        "  Resumable: a subject already corresponded with the same input file (path, size, mtime), template and\n"
        "  options is not redone (DIR/<method>/.stamps). Subjects are registered pairwise to the template\n"
        "  (`--groupwise 0`), so each depends only on its own input. A subject that fails is reported in qc.json\n"
        "  and on stderr; the others complete; the exit status is then 1. Progress on stderr.\n",
        build_have_augment_ccbd ? "available" : "not available yet: needs ccbd.h and `ssm augment`");
}

static int build_method_ok(const char *name)
{
    size_t i;
    for (i = 0; i < BUILD_NMETHODS; i++)
        if (!strcmp(name, build_methods[i].name)) {
            if (build_methods[i].available) return 1;
            fprintf(stderr, "ssm build: --method %s is not available in this build (%s)\n", name, build_methods[i].note);
            return 0;
        }
    fprintf(stderr, "ssm build: unknown --method %s (", name);
    for (i = 0; i < BUILD_NMETHODS; i++) fprintf(stderr, "%s%s", i ? ", " : "", build_methods[i].name);
    fprintf(stderr, ", all)\n");
    return 0;
}

int cmd_build(int argc, char **argv)
{
    build_opts o;
    rep_build b;
    char **inputs = (char **)calloc((size_t)argc + 1, sizeof(char *)), **excl = (char **)calloc((size_t)argc + 1, sizeof(char *));
    char mbuf[256] = "", cmdline[4096];
    size_t ni = 0, ne = 0, count = 0, i;
    int a, rc;
    const char *augment = NULL;
    memset(&o, 0, sizeof o);
    o.jobs = 1; o.samples = 1000; o.extra = "";
    if (!inputs || !excl) { free(inputs); free(excl); return CLI_EFAIL; }
    snprintf(cmdline, sizeof cmdline, "ssm build");
    for (a = 0; a < argc; a++) {
        size_t l = strlen(cmdline);
        if (l + 2 < sizeof cmdline) snprintf(cmdline + l, sizeof cmdline - l, " %s", argv[a]);
    }
#define BUILD_NEED(opt) do { if (a + 1 >= argc) { fprintf(stderr, "ssm build: %s needs a value\n", opt); goto usage; } } while (0)
    for (a = 0; a < argc; a++) {
        if (!strcmp(argv[a], "--quiet")) continue;
        else if (!strcmp(argv[a], "--help") || !strcmp(argv[a], "-h")) { build_usage(stdout); free(inputs); free(excl); return CLI_OK; }
        else if (!strcmp(argv[a], "--out")) { BUILD_NEED("--out"); o.out = argv[++a]; }
        else if (!strcmp(argv[a], "--template")) { BUILD_NEED("--template"); o.tmpl = argv[++a]; }
        else if (!strcmp(argv[a], "--title")) { BUILD_NEED("--title"); o.title = argv[++a]; }
        else if (!strcmp(argv[a], "--correspond-options")) { BUILD_NEED("--correspond-options"); o.extra = argv[++a]; }
        else if (!strcmp(argv[a], "--exclude")) { BUILD_NEED("--exclude"); excl[ne++] = argv[++a]; }
        else if (!strcmp(argv[a], "--jobs")) { BUILD_NEED("--jobs"); if (cli_parse_size("--jobs", argv[++a], &o.jobs, 1, 256)) goto usage; }
        else if (!strcmp(argv[a], "--groupwise")) { BUILD_NEED("--groupwise"); if (cli_parse_size("--groupwise", argv[++a], &o.groupwise, 0, 10)) goto usage; }
        else if (!strcmp(argv[a], "--samples")) { BUILD_NEED("--samples"); if (cli_parse_size("--samples", argv[++a], &o.samples, 1, 10000000)) goto usage; }
        else if (!strcmp(argv[a], "--count")) { BUILD_NEED("--count"); if (cli_parse_size("--count", argv[++a], &count, 1, 100000)) goto usage; }
        else if (!strcmp(argv[a], "--augment")) { BUILD_NEED("--augment"); augment = argv[++a]; }
        else if (!strcmp(argv[a], "--method")) {
            BUILD_NEED("--method");
            ++a;
            if (strlen(mbuf) + strlen(argv[a]) + 2 >= sizeof mbuf) { fprintf(stderr, "ssm build: too many --method values\n"); goto usage; }
            snprintf(mbuf + strlen(mbuf), sizeof mbuf - strlen(mbuf), "%s%s", mbuf[0] ? "," : "", argv[a]);
        }
        else if (argv[a][0] == '-' && argv[a][1]) { fprintf(stderr, "ssm build: unknown option %s\n", argv[a]); goto usage; }
        else inputs[ni++] = argv[a];
    }
    if (!o.out || ni < 1) { fprintf(stderr, "ssm build: --out DIR and at least one INPUT are required\n"); goto usage; }
    if (augment) {
        if (strcmp(augment, "ccbd") && strcmp(augment, "nrm")) { fprintf(stderr, "ssm build: --augment expects ccbd or nrm\n"); goto usage; }
        if (!build_have_augment_ccbd) { fprintf(stderr, "ssm build: --augment ccbd is not available in this build (needs ccbd.h and `ssm augment`)\n"); free(inputs); free(excl); return CLI_EUSAGE; }
        if (!count) { fprintf(stderr, "ssm build: --augment ccbd needs --count N\n"); goto usage; }
    }
    if (!mbuf[0]) snprintf(mbuf, sizeof mbuf, "%s", cli_is_volume_path(inputs[0]) ? "gadsm" : "nicp");
    {
        char *t = strtok(mbuf, ",");
        while (t) {
            if (!strcmp(t, "all")) {
                for (i = 0; i < BUILD_NMETHODS; i++) {
                    size_t j, dup = 0;
                    if (!build_methods[i].available) continue;
                    if (!strcmp(build_methods[i].name, "gadsm") && !cli_is_volume_path(inputs[0])) continue;   /* needs volumes */
                    for (j = 0; j < o.n_methods; j++) dup |= !strcmp(o.methods[j], build_methods[i].name);
                    if (!dup && o.n_methods < 8) o.methods[o.n_methods++] = build_methods[i].name;
                }
            } else {
                size_t j, dup = 0;
                if (!build_method_ok(t)) { free(inputs); free(excl); return CLI_EUSAGE; }
                for (j = 0; j < o.n_methods; j++) dup |= !strcmp(o.methods[j], t);
                for (j = 0; j < BUILD_NMETHODS && !dup && o.n_methods < 8; j++)
                    if (!strcmp(build_methods[j].name, t)) o.methods[o.n_methods++] = build_methods[j].name;
            }
            t = strtok(NULL, ",");
        }
    }
    for (i = 0; i < o.n_methods; i++) {
        size_t j;
        if (strcmp(o.methods[i], "gadsm")) continue;
        for (j = 0; j < ni; j++)
            if (!cli_is_volume_path(inputs[j])) {
                fprintf(stderr, "ssm build: --method gadsm needs label volumes; %s is a mesh (use nicp or naive)\n", inputs[j]);
                free(inputs); free(excl);
                return CLI_EUSAGE;
            }
        if (o.tmpl && !cli_is_volume_path(o.tmpl)) {
            fprintf(stderr, "ssm build: --method gadsm needs a label volume as --template, got %s\n", o.tmpl);
            free(inputs); free(excl);
            return CLI_EUSAGE;
        }
    }
    o.inputs = inputs; o.n_inputs = ni; o.exclude = excl; o.n_exclude = ne;
    o.augment = augment; o.augment_count = count;
    o.title = o.title ? o.title : "ssm build report";
    o.command = cmdline;
    rc = build_run(&o, &b);
    if (b.m) {
        char path[4200];
        build_print_table(stdout, &b);
        cli_join(path, sizeof path, o.out, "report", ".html");
        printf("report: %s\n", path);
    }
    build_summary_free(&b);
    free(inputs); free(excl);
    return rc;
usage:
    build_usage(stderr);
    free(inputs); free(excl);
    return CLI_EUSAGE;
}

