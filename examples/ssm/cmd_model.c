/* ssm eval | model | sample | project: the statistical model and its quality figures. */
#include "cli.h"
#include "jobs.h"   /* cli_augment_files */
#include "shape_io.h"
#include "ssm_pca.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>

static int parse_align(const char *s, int *align)
{
    if (!strcmp(s, "similarity")) *align = SSM_ALIGN_SIMILARITY;
    else if (!strcmp(s, "rigid")) *align = SSM_ALIGN_RIGID;
    else if (!strcmp(s, "translation")) *align = SSM_ALIGN_TRANSLATION;
    else if (!strcmp(s, "none")) *align = SSM_ALIGN_NONE;
    else { fprintf(stderr, "ssm: --align expects similarity|rigid|translation|none, got '%s'\n", s); return -1; }
    return 0;
}

static const char *align_name(int a)
{
    switch (a) {
    case SSM_ALIGN_RIGID: return "rigid";
    case SSM_ALIGN_TRANSLATION: return "translation";
    case SSM_ALIGN_NONE: return "none";
    default: return "similarity";
    }
}

/* Collect positional arguments (files) after options; returns count, files in place. */
static void eval_progress(void *user, const char *stage, size_t done, size_t total)
{
    (void)user;
    if (cli_progress_tty())   /* redrawn in place on a terminal; on a log one line per finished stage */
        cli_progress("\rssm eval: %s %lu/%lu%s", stage, (unsigned long)done, (unsigned long)total, done == total ? "\n" : "");
    else if (done == total)
        cli_progress("ssm eval: %s %lu/%lu\n", stage, (unsigned long)done, (unsigned long)total);
}

/* v in fmt, or "null" right-aligned in width when it was not computed (NaN) */
static void num_or_null(char *buf, size_t n, const char *fmt, int width, double v)
{
    if (isfinite(v)) snprintf(buf, n, fmt, v); else snprintf(buf, n, "%*s", width, "null");
}

#define NEED_ARG(opt) do { if (a + 1 >= argc) { fprintf(stderr, "ssm: %s needs a value\n", opt); goto usage; } } while (0)

/* Step of cmd_eval: the artificial shapes of `ssm augment --out DIR` appended to the nf real
   files (the seed's protocol, CCBD: leave-one-out over the real shapes only, the artificial ones
   always in training, specificity against the real shapes); src[i] = the real shape artificial
   shape i was made from (left out with it), (size_t)-1 for shapes sampled from a model of all
   (counted in *n_model_made). 0, or -1 with the message printed. */
static int eval_add_augment(const char *augment, int nf, char ***files, char ***aug, char ***aug_src, size_t *n_aug,
                            size_t **src_out, size_t *n_model_made)
{
    char **all;
    size_t i, *src;
    if (cli_augment_files(augment, aug, aug_src, n_aug)) return -1;
    src = (size_t *)malloc((*n_aug ? *n_aug : 1) * sizeof *src);
    if (!src) { fprintf(stderr, "ssm eval: out of memory\n"); return -1; }
    *src_out = src;
    for (i = 0; i < *n_aug; i++) {
        int f;
        src[i] = (size_t)-1;
        for (f = 0; f < nf; f++) if ((*aug_src)[i] && !strcmp((*aug_src)[i], (*files)[f])) { src[i] = (size_t)f; break; }
        if (!(*aug_src)[i]) (*n_model_made)++;
    }
    if (*n_model_made)
        fprintf(stderr, "ssm eval: note: %lu artificial shapes were sampled from a model of all the real shapes "
                        "(pcafem/covedit): every fold sees them, so G(M) is not an independent leave-one-out\n",
                (unsigned long)*n_model_made);
    all = (char **)realloc(*files, ((size_t)nf + *n_aug + 1) * sizeof(char *));
    if (!all) { fprintf(stderr, "ssm eval: out of memory\n"); return -1; }
    *files = all;
    for (i = 0; i < *n_aug; i++) all[nf + (int)i] = (*aug)[i];
    return 0;
}

/* Steps of cmd_eval: the result as JSON (docs/cli.md) or as the table; a value not computed (G
   with K = 2, --no-spec-mm) is null in both. */
static void eval_print_json(const ssm_eval_result *rp, const size_t *modes, size_t nm, size_t Kr, size_t N,
                            size_t samples, uint64_t seed, const char *augment, size_t n_aug, size_t n_model_made,
                            int align, int uniform)
{
    const ssm_eval_result res = *rp;
    printf("{\n  \"shapes\": %lu,\n  \"points\": %lu,\n  \"samples\": %lu,\n  \"seed\": %llu,\n",
           (unsigned long)Kr, (unsigned long)N, (unsigned long)samples, (unsigned long long)seed);
    if (augment) {
        printf("  \"augment\": "); cli_json_string(stdout, augment);
        printf(",\n  \"artificial_shapes\": %lu,\n  \"artificial_from_a_model_of_all\": %lu,\n"
               "  \"protocol\": \"leave-one-out over the real shapes; the artificial ones in training except those made from the left-out shape; specificity against the real shapes\",\n",
               (unsigned long)n_aug, (unsigned long)n_model_made);
    }
    printf("  \"align\": \"%s\",\n  \"sampling\": \"%s\",\n", align_name(align), uniform ? "uniform3" : "gaussian");
    printf("  \"conventions\": {\"_mm\": \"mean per-vertex Euclidean distance (input units, mm)\", "
           "\"_sq\": \"squared norm of the whole 3N shape-vector difference (Davies)\"},\n");
    cli_json_size_array(stdout, "modes", modes, nm, 0);
    {
        const struct { const char *key; const double *v; } cols[] = {
            {"variance", res.variance}, {"compactness", res.compactness}, {"compactness_sd", res.compactness_sd},
            {"compactness_ratio", res.compactness_ratio}, {"generalization_mm", res.gen_mm},
            {"generalization_mm_sd", res.gen_mm_sd}, {"generalization_sq", res.gen_sq},
            {"generalization_sq_sd", res.gen_sq_sd}, {"specificity_mm", res.spec_mm},
            {"specificity_mm_sd", res.spec_mm_sd}, {"specificity_sq", res.spec_sq}, {"specificity_sq_sd", res.spec_sq_sd}};
        size_t c, ncol = sizeof cols / sizeof cols[0];
        for (c = 0; c < ncol; c++) cli_json_array(stdout, cols[c].key, cols[c].v, nm, c + 1 == ncol);
    }
    printf("}\n");
}

static void eval_print_table(const ssm_eval_result *rp, const size_t *modes, size_t nm, size_t Kr, size_t N,
                             size_t samples, uint64_t seed, const char *augment, size_t n_aug, int align, int uniform)
{
    const ssm_eval_result res = *rp;
    size_t i;
    printf("# %lu shapes, %lu points, %s alignment, %lu specificity samples (seed %llu, %s)\n",
           (unsigned long)Kr, (unsigned long)N, align_name(align), (unsigned long)samples,
           (unsigned long long)seed, uniform ? "uniform +-3 sd" : "gaussian");
    if (augment)
        printf("# + %lu artificial shapes from %s, always in training (leave-one-out over the real shapes only)\n",
               (unsigned long)n_aug, augment);
    printf("# _mm: mean per-vertex distance (mm); _sq: squared norm of the 3N shape vector (Davies)\n");
    printf("%4s %12s %12s %7s %10s %9s %10s %9s %12s %12s\n", "M", "variance", "C(M)", "C/total",
           "G_mm", "G_mm_sd", "S_mm", "S_mm_sd", "G_sq", "S_sq");
    for (i = 0; i < nm; i++) {   /* a value not computed (G with K = 2, --no-spec-mm) is null, as in --json */
        char c[6][16];
        num_or_null(c[0], 16, "%10.5g", 10, res.gen_mm[i]); num_or_null(c[1], 16, "%9.4g", 9, res.gen_mm_sd[i]);
        num_or_null(c[2], 16, "%10.5g", 10, res.spec_mm[i]); num_or_null(c[3], 16, "%9.4g", 9, res.spec_mm_sd[i]);
        num_or_null(c[4], 16, "%12.6g", 12, res.gen_sq[i]); num_or_null(c[5], 16, "%12.6g", 12, res.spec_sq[i]);
        printf("%4lu %12.6g %12.6g %7.4f %s %s %s %s %s %s\n", (unsigned long)modes[i],
               res.variance[i], res.compactness[i], res.compactness_ratio[i], c[0], c[1], c[2], c[3], c[4], c[5]);
    }
}

int cmd_eval(int argc, char **argv)
{
    int json = 0, a, nf = 0, align = SSM_ALIGN_SIMILARITY, uniform = 0, skip_spec_mm = 0;
    size_t maxm = 0, samples = 10000, N = 0, K, nm, i, n_aug = 0, Kr;
    const char *augment = NULL;
    char **aug = NULL, **aug_src = NULL, **owned = NULL;
    size_t *src = NULL, n_model_made = 0, nowned = 0;
    uint64_t seed = 0;
    char **files = (char **)calloc((size_t)argc + 1, sizeof(char *));
    double *X = NULL;
    size_t *modes = NULL;
    double *arr = NULL;
    ssm_eval_params ep;
    ssm_eval_result res;
    ssm_result r;
    int rc = CLI_EFAIL;
    const char *segment = NULL, *segment_init = NULL;   /* --segment DIR: cmd_fit.c */
    if (!files) { fprintf(stderr, "ssm eval: out of memory\n"); return CLI_EFAIL; }
    for (a = 0; a < argc; a++) {
        if (!strcmp(argv[a], "--json")) json = 1;
        else if (!strcmp(argv[a], "--quiet")) continue;
        else if (!strcmp(argv[a], "--uniform")) uniform = 1;
        else if (!strcmp(argv[a], "--no-spec-mm")) skip_spec_mm = 1;
        else if (!strcmp(argv[a], "--modes")) { NEED_ARG("--modes"); if (cli_parse_size("--modes", argv[++a], &maxm, 1, 1000000)) goto usage; }
        else if (!strcmp(argv[a], "--samples")) { NEED_ARG("--samples"); if (cli_parse_size("--samples", argv[++a], &samples, 1, 100000000)) goto usage; }
        else if (!strcmp(argv[a], "--seed")) { NEED_ARG("--seed"); if (cli_parse_u64("--seed", argv[++a], &seed)) goto usage; }
        else if (!strcmp(argv[a], "--align")) { NEED_ARG("--align"); if (parse_align(argv[++a], &align)) goto usage; }
        else if (!strcmp(argv[a], "--augment")) { NEED_ARG("--augment"); augment = argv[++a]; }
        else if (!strcmp(argv[a], "--segment")) { NEED_ARG("--segment"); segment = argv[++a]; }
        else if (!strcmp(argv[a], "--segment-init")) { NEED_ARG("--segment-init"); segment_init = argv[++a]; }
        else if (!strcmp(argv[a], "--help")) goto usage;
        else if (argv[a][0] == '-' && argv[a][1]) { fprintf(stderr, "ssm eval: unknown option %s\n", argv[a]); goto usage; }
        else files[nf++] = argv[a];
    }
    if (cli_expand_dirs("eval", &nf, &files, &owned, &nowned)) goto done;   /* DIR: the files of DIR/qc.json's manifest */
    if (nf < 2) { fprintf(stderr, "ssm eval: needs at least 2 shapes, got %d\n", nf); goto usage; }
    Kr = (size_t)nf;
    if (segment) { rc = cli_eval_segment(nf, files, segment, segment_init, json); goto done; }
    if (augment) {
        if (nf < 3) { fprintf(stderr, "ssm eval: --augment needs at least 3 real shapes, got %d\n", nf); goto usage; }
        if (eval_add_augment(augment, nf, &files, &aug, &aug_src, &n_aug, &src, &n_model_made)) goto done;
    }
    if (cli_load_shapes("eval", nf + (int)n_aug, files, &X, &N, NULL, NULL)) goto done;
    K = Kr + n_aug;
    nm = K - 1;
    if (maxm && maxm < nm) nm = maxm;
    if (3 * N < nm) nm = 3 * N;
    modes = (size_t *)malloc(nm * sizeof *modes);
    arr = (double *)calloc(nm * 13, sizeof(double));
    if (!modes || !arr) { fprintf(stderr, "ssm eval: out of memory\n"); goto done; }
    for (i = 0; i < nm; i++) modes[i] = i + 1;
    memset(&ep, 0, sizeof ep);
    ep.align = align; ep.n_samples = samples; ep.seed = seed; ep.n_train_only = n_aug; ep.train_only_source = src;
    ep.distribution = uniform ? SSM_SAMPLE_UNIFORM3 : SSM_SAMPLE_GAUSSIAN;
    ep.flags = skip_spec_mm ? SSM_EVAL_NO_SPEC_MM : 0;
    /* Leave-one-out needs K >= 3: with two shapes G(M) is reported as null. */
    if (K < 3) ep.flags |= SSM_EVAL_NO_GENERALIZATION;
    ep.progress = eval_progress;
    memset(&res, 0, sizeof res);
    res.variance = arr; res.compactness = arr + nm; res.compactness_sd = arr + 2 * nm;
    res.compactness_ratio = arr + 3 * nm; res.gen_mm = arr + 4 * nm; res.gen_mm_sd = arr + 5 * nm;
    res.gen_sq = arr + 6 * nm; res.gen_sq_sd = arr + 7 * nm; res.spec_mm = arr + 8 * nm;
    res.spec_mm_sd = arr + 9 * nm; res.spec_sq = arr + 10 * nm; res.spec_sq_sd = arr + 11 * nm;
    cli_progress("ssm eval: %lu shapes of %lu points, M = 1..%lu, %lu specificity samples\n",
                 (unsigned long)K, (unsigned long)N, (unsigned long)nm, (unsigned long)samples);
    r = ssm_evaluate(&res, X, K, N, modes, nm, &ep, NULL);
    if (r != SSM_OK) {
        cli_shapes_error("eval", r == SSM_ERR_DEGENERATE, ssm_result_string(r), K);
        goto done;
    }
    if (skip_spec_mm) for (i = 0; i < nm; i++) res.spec_mm[i] = res.spec_mm_sd[i] = NAN;
    if (K < 3) for (i = 0; i < nm; i++) res.gen_mm[i] = res.gen_mm_sd[i] = res.gen_sq[i] = res.gen_sq_sd[i] = NAN;
    if (json) eval_print_json(&res, modes, nm, Kr, N, samples, seed, augment, n_aug, n_model_made, align, uniform);
    else eval_print_table(&res, modes, nm, Kr, N, samples, seed, augment, n_aug, align, uniform);
    rc = CLI_OK;
    goto done;
usage:
    fprintf(stderr, "usage: ssm eval [--json] [--modes M] [--samples N] [--seed S] [--align similarity|rigid|translation|none]\n"
                    "                [--uniform] [--no-spec-mm] [--augment DIR] SHAPE...   (at least 2 corresponded meshes)\n"
                    "       SHAPE may be a directory of `ssm correspond`: the files its qc.json lists (\"files\": this run's)\n"
                    "       --augment DIR: the artificial shapes of `ssm augment --out DIR` join every model (leave-one-out\n"
                    "       over the real SHAPEs only, specificity against them)\n"
                    "       --segment DIR [--segment-init gmm|mean]: leave-one-out fitting (ssm fit) of the model of the other\n"
                    "       SHAPEs to each one's label volume DIR/<name>.nii.gz: Dice, mean and Hausdorff surface distance\n");
    rc = CLI_EUSAGE;
done:
    free(X); free(modes); free(arr); free(files);
    cli_expand_free(owned, nowned);
    cli_augment_files_free(aug, n_aug);
    cli_augment_files_free(aug_src, n_aug);
    free(src);
    return rc;
}

int cmd_model(int argc, char **argv)
{
    int a, nf = 0, align = SSM_ALIGN_SIMILARITY, rc = CLI_EFAIL;
    size_t N = 0, count = 0, K, bytes, written = 0, nt = 0;
    double frac = 0.98;
    int have_frac = 0;
    const char *out = NULL;
    char **files = (char **)calloc((size_t)argc + 1, sizeof(char *));
    double *X = NULL;
    uint32_t *tris = NULL;
    void *buf = NULL;
    char err[512];
    ssm_model m;
    ssm_fit_params fp;
    ssm_result r;
    memset(&m, 0, sizeof m);
    if (!files) return CLI_EFAIL;
    for (a = 0; a < argc; a++)   /* sharded / fixed-reference models: cmd_scale.c */
        if (!strcmp(argv[a], "--merge") || !strcmp(argv[a], "--reference") || !strcmp(argv[a], "--list") || !strcmp(argv[a], "--eigen") ||
            !strcmp(argv[a], "--merge-mean")) { free(files); return cli_model_merge(argc, argv); }
    for (a = 0; a < argc; a++) {
        if (!strcmp(argv[a], "--quiet")) continue;
        else if (!strcmp(argv[a], "--out")) { NEED_ARG("--out"); out = argv[++a]; }
        else if (!strcmp(argv[a], "--modes")) { NEED_ARG("--modes"); if (cli_parse_size("--modes", argv[++a], &count, 1, 1000000)) goto usage; }
        else if (!strcmp(argv[a], "--variance")) { NEED_ARG("--variance"); if (cli_parse_double("--variance", argv[++a], &frac) || frac <= 0 || frac > 1) { fprintf(stderr, "ssm model: --variance expects a fraction in (0, 1], got '%s'\n", argv[a]); goto usage; } have_frac = 1; }
        else if (!strcmp(argv[a], "--align")) { NEED_ARG("--align"); if (parse_align(argv[++a], &align)) goto usage; }
        else if (!strcmp(argv[a], "--help")) goto usage;
        else if (argv[a][0] == '-' && argv[a][1]) { fprintf(stderr, "ssm model: unknown option %s\n", argv[a]); goto usage; }
        else files[nf++] = argv[a];
    }
    if (count && have_frac) { fprintf(stderr, "ssm model: --modes and --variance both choose the number of modes; give one\n"); goto usage; }
    if (!out) { fprintf(stderr, "ssm model: --out MODEL is required\n"); goto usage; }
    if (nf < 2) { fprintf(stderr, "ssm model: needs at least 2 shapes, got %d\n", nf); goto usage; }
    if (cli_load_shapes("model", nf, files, &X, &N, &tris, &nt)) goto done;
    K = (size_t)nf;
    memset(&fp, 0, sizeof fp);
    fp.align = align;
    if (count) { fp.mode_rule = SSM_MODES_COUNT; fp.n_modes = count; }
    else { fp.mode_rule = SSM_MODES_VARIANCE; fp.variance_fraction = frac; }
    /* X is not needed afterwards: GPA aligns it in place (aligned may equal shapes), which saves a
       K x 3N copy and its first touch (0.2 s of page faults at 200 x 40962) */
    r = ssm_model_fit(&m, X, NULL, X, K, N, &fp, NULL);
    if (r != SSM_OK) { cli_shapes_error("model", r == SSM_ERR_DEGENERATE, ssm_result_string(r), K); goto done; }
    bytes = ssm_model_save_size(&m);
    buf = bytes ? malloc(bytes) : NULL;
    if (!buf) { fprintf(stderr, "ssm model: out of memory\n"); goto done; }
    r = ssm_model_save_mem(&m, buf, bytes, &written);
    if (r != SSM_OK) { fprintf(stderr, "ssm model: %s: %s\n", out, ssm_result_string(r)); goto done; }
    if (cli_write_atomic(out, buf, written, err, sizeof err)) { fprintf(stderr, "ssm model: %s: %s\n", out, err); goto done; }
    {
        double kept = 0.0; size_t j;
        for (j = 0; j < m.n_modes; j++) kept += (double)m.variances[j];
        cli_progress("ssm model: %lu shapes, %lu points, %lu modes (%.2f%% of the variance) -> %s\n",
                     (unsigned long)K, (unsigned long)N, (unsigned long)m.n_modes,
                     m.total_variance > 0 ? 100.0 * kept / m.total_variance : 100.0, out);
    }
    printf("{\"model\": "); cli_json_string(stdout, out);
    printf(", \"shapes\": %lu, \"points\": %lu, \"modes\": %lu}\n", (unsigned long)K, (unsigned long)N, (unsigned long)m.n_modes);
    rc = CLI_OK;
    goto done;
usage:
    fprintf(stderr, "usage: ssm model [--modes M | --variance F] [--align similarity|rigid|translation|none] --out MODEL SHAPE...\n"
                    "       (default: modes explaining 98%% of the variance)\n"
                    "       ssm model --merge [--modes M | --variance F] [--eigen auto|partial|dense] --out MODEL SHARD...   (the shards of ssm gram)\n"
                    "       ssm model --merge-mean --out MEAN.vtk SHARD...   (the next reference of a sharded GPA, from the shards of a mean pass of ssm gram)\n"
                    "       ssm model --reference MESH [--list FILE] [--modes M | --variance F] --out MODEL SHAPE...   (aligned to MESH, one process)\n");
    rc = CLI_EUSAGE;
done:
    ssm_model_free(&m);
    free(X); free(tris); free(buf); free(files);
    return rc;
}

static int load_model(const char *cmd, const char *path, ssm_model *m)
{
    ssm_result r;
    if (cli_check_file(cmd, "--model", path)) return -1;
    r = ssm_model_load_file(m, path, NULL);
    if (r != SSM_OK) { fprintf(stderr, "ssm %s: %s: %s\n", cmd, path, ssm_result_string(r)); return -1; }
    return 0;
}

int cmd_sample(int argc, char **argv)
{
    int a, uniform = 0, rc = CLI_EFAIL;
    size_t count = 0, i, j, width;
    uint64_t seed = 0;
    int have_seed = 0;
    const char *model = NULL, *out = NULL, *like = NULL, *fmtname = "vtk";
    ssm_model m;
    ssm_rng rng;
    sio_mesh ref, sm;
    sio_error e;
    sio_format fmt;
    double *shape = NULL, *b = NULL;
    char path[4096], name[64];
    memset(&m, 0, sizeof m);
    memset(&ref, 0, sizeof ref);
    for (a = 0; a < argc; a++) {
        if (!strcmp(argv[a], "--quiet")) continue;
        else if (!strcmp(argv[a], "--model")) { NEED_ARG("--model"); model = argv[++a]; }
        else if (!strcmp(argv[a], "--out")) { NEED_ARG("--out"); out = argv[++a]; }
        else if (!strcmp(argv[a], "--like")) { NEED_ARG("--like"); like = argv[++a]; }
        else if (!strcmp(argv[a], "--format")) { NEED_ARG("--format"); fmtname = argv[++a]; }
        else if (!strcmp(argv[a], "--count")) { NEED_ARG("--count"); if (cli_parse_size("--count", argv[++a], &count, 1, 100000000)) goto usage; }
        else if (!strcmp(argv[a], "--seed")) { NEED_ARG("--seed"); if (cli_parse_u64("--seed", argv[++a], &seed)) goto usage; have_seed = 1; }
        else if (!strcmp(argv[a], "--uniform")) uniform = 1;
        else if (!strcmp(argv[a], "--help")) goto usage;
        else { fprintf(stderr, "ssm sample: unexpected argument %s\n", argv[a]); goto usage; }
    }
    if (!model || !out || !count || !have_seed) { fprintf(stderr, "ssm sample: --model, --count, --seed and --out are required\n"); goto usage; }
    {
        char probe[16];
        snprintf(probe, sizeof probe, "x.%s", fmtname);
        fmt = sio_format_from_path(probe);
        if (fmt == SIO_AUTO) { fprintf(stderr, "ssm sample: unknown --format %s (vtk, ply, stl, obj, off)\n", fmtname); goto usage; }
    }
    if (load_model("sample", model, &m)) goto done;
    if (like) {
        memset(&e, 0, sizeof e);
        if (sio_read_mesh_file(&ref, like, &e) != SIO_OK) { fprintf(stderr, "ssm sample: %s: %s\n", like, e.msg); goto done; }
        if (ref.nv != m.n_points) {
            fprintf(stderr, "ssm sample: %s: has %lu points, the model %lu\n", like, (unsigned long)ref.nv, (unsigned long)m.n_points);
            goto done;
        }
    }
    if (cli_mkdirs(out)) { fprintf(stderr, "ssm sample: %s: cannot create directory\n", out); goto done; }
    { char ext[16]; snprintf(ext, sizeof ext, ".%s", fmtname); cli_mark_stale_prefix("sample", out, "sample_", ext); }
    shape = (double *)malloc(sizeof(double) * 3 * m.n_points);
    b = (double *)malloc(sizeof(double) * (m.n_modes ? m.n_modes : 1));
    if (!shape || !b) { fprintf(stderr, "ssm sample: out of memory\n"); goto done; }
    ssm_rng_seed(&rng, seed);
    for (width = 1, j = count; j >= 10; j /= 10) width++;
    for (i = 0; i < count; i++) {
        ssm_result r = ssm_sample(&m, shape, b, m.n_modes, uniform ? SSM_SAMPLE_UNIFORM3 : SSM_SAMPLE_GAUSSIAN, &rng);
        if (r != SSM_OK) { fprintf(stderr, "ssm sample: %s: %s\n", model, ssm_result_string(r)); goto done; }
        snprintf(name, sizeof name, "sample_%0*lu", (int)width, (unsigned long)i);
        { char ext[16]; snprintf(ext, sizeof ext, ".%s", fmtname);
          if (cli_join(path, sizeof path, out, name, ext)) { fprintf(stderr, "ssm sample: %s: path too long\n", out); goto done; } }
        memset(&sm, 0, sizeof sm);
        sm.nv = m.n_points; sm.v = shape;
        if (like) { sm.nt = ref.nt; sm.t = ref.t; }
        memset(&e, 0, sizeof e);
        if (sio_write_mesh_file(path, &sm, fmt, &e) != SIO_OK) { fprintf(stderr, "ssm sample: %s: %s\n", path, e.msg); goto done; }
        { char st[4200]; snprintf(st, sizeof st, "%s.stale", path); remove(st); }   /* written again: the earlier copy goes */
        printf("%s", path);
        for (j = 0; j < m.n_modes; j++) printf(" %.6g", b[j]);
        printf("\n");
    }
    cli_progress("ssm sample: %lu shapes -> %s\n", (unsigned long)count, out);
    rc = CLI_OK;
    goto done;
usage:
    fprintf(stderr, "usage: ssm sample --model MODEL --count N --seed S [--uniform] [--like MESH] [--format vtk|ply|stl|obj|off] --out DIR\n"
                    "       (--like MESH gives the triangles; prints each file and its b)\n");
    rc = CLI_EUSAGE;
done:
    ssm_model_free(&m);
    sio_mesh_free(&ref);
    free(shape); free(b);
    return rc;
}

int cmd_project(int argc, char **argv)
{
    int a, nf = 0, json = 0, rc = CLI_EFAIL, align = -1, clamp = 0;
    size_t f, j;
    const char *model = NULL;
    char **files = (char **)calloc((size_t)argc + 1, sizeof(char *));
    ssm_model m;
    double *b = NULL, *rec = NULL;
    memset(&m, 0, sizeof m);
    if (!files) return CLI_EFAIL;
    for (a = 0; a < argc; a++) {
        if (!strcmp(argv[a], "--quiet")) continue;
        else if (!strcmp(argv[a], "--model")) { NEED_ARG("--model"); model = argv[++a]; }
        else if (!strcmp(argv[a], "--json")) json = 1;
        else if (!strcmp(argv[a], "--clamp")) clamp = 1;
        else if (!strcmp(argv[a], "--align")) { NEED_ARG("--align"); if (parse_align(argv[++a], &align)) goto usage; }
        else if (!strcmp(argv[a], "--help")) goto usage;
        else if (argv[a][0] == '-' && argv[a][1]) { fprintf(stderr, "ssm project: unknown option %s\n", argv[a]); goto usage; }
        else files[nf++] = argv[a];
    }
    if (!model || nf < 1) { fprintf(stderr, "ssm project: --model MODEL and at least one SHAPE are required\n"); goto usage; }
    if (load_model("project", model, &m)) goto done;
    if (align < 0) align = m.align;   /* align as the training shapes were */
    b = (double *)malloc(sizeof(double) * (m.n_modes ? m.n_modes : 1));
    rec = (double *)malloc(sizeof(double) * 3 * m.n_points);
    if (!b || !rec) { fprintf(stderr, "ssm project: out of memory\n"); goto done; }
    if (json) printf("[\n");
    for (f = 0; f < (size_t)nf; f++) {
        double *X = NULL, res = 0.0;
        size_t N = 0, p;
        ssm_project_params pp;
        ssm_transform xf;
        ssm_result r;
        if (cli_load_shapes("project", 1, files + f, &X, &N, NULL, NULL)) goto done;
        if (N != m.n_points) {
            fprintf(stderr, "ssm project: %s: has %lu points, the model %lu\n", files[f], (unsigned long)N, (unsigned long)m.n_points);
            free(X); goto done;
        }
        memset(&pp, 0, sizeof pp);
        pp.align = align; pp.clamp = clamp;
        r = ssm_project(&m, b, m.n_modes, &xf, X, &pp, NULL);
        if (r != SSM_OK) { fprintf(stderr, "ssm project: %s: %s\n", files[f], ssm_result_string(r)); free(X); goto done; }
        /* Residual: distance of the aligned shape from its reconstruction, mean per vertex. */
        ssm_transform_apply(&xf, X, X, N);
        ssm_reconstruct(&m, rec, b, m.n_modes);
        for (p = 0; p < N; p++) {
            double dx = X[3 * p] - rec[3 * p], dy = X[3 * p + 1] - rec[3 * p + 1], dz = X[3 * p + 2] - rec[3 * p + 2];
            res += sqrt(dx * dx + dy * dy + dz * dz);
        }
        res /= (double)N;
        if (json) {
            printf("  {\"file\": "); cli_json_string(stdout, files[f]);
            printf(", \"residual_mm\": %.10g, \"b\": [", res);
            for (j = 0; j < m.n_modes; j++) printf("%s%.10g", j ? ", " : "", b[j]);
            printf("]}%s\n", f + 1 < (size_t)nf ? "," : "");
        } else {
            printf("%s", files[f]);
            for (j = 0; j < m.n_modes; j++) printf(" %.6g", b[j]);
            printf("   # residual %.4g mm\n", res);
        }
        free(X);
    }
    if (json) printf("]\n");
    rc = CLI_OK;
    goto done;
usage:
    fprintf(stderr, "usage: ssm project --model MODEL [--clamp] [--align similarity|rigid|translation|none] [--json] SHAPE...\n");
    rc = CLI_EUSAGE;
done:
    ssm_model_free(&m);
    free(b); free(rec); free(files);
    return rc;
}

size_t cli_nearest_to_mean(const double *X, size_t K, size_t N, const int *ok)
{
    size_t k, i, m = 0, best_k = 0, *idx = (size_t *)malloc(K * sizeof(size_t));
    double *S = NULL, *A = NULL, *mean = NULL, best = HUGE_VAL;
    for (k = 0; idx && k < K; k++) if (ok[k]) idx[m++] = k;
    if (!idx || m == 0) { free(idx); return 0; }
    if (m < 3) { best_k = idx[0]; free(idx); return best_k; }
    S = (double *)malloc(sizeof(double) * 3 * N * m);
    A = (double *)malloc(sizeof(double) * 3 * N * m);
    mean = (double *)malloc(sizeof(double) * 3 * N);
    if (S && A && mean) {
        for (k = 0; k < m; k++) memcpy(S + 3 * N * k, X + 3 * N * idx[k], sizeof(double) * 3 * N);
        ssm_result r = ssm_gpa(A, mean, NULL, NULL, S, m, N, NULL, NULL);
        best_k = idx[0];
        if (r == SSM_OK || r == SSM_ERR_NOCONVERGE) {   /* outputs are written either way */
            for (k = 0; k < m; k++) {
                double d = 0;
                for (i = 0; i < 3 * N; i++) { double e = A[3 * N * k + i] - mean[i]; d += e * e; }
                if (d < best) { best = d; best_k = idx[k]; }
            }
        }
    }
    free(S); free(A); free(mean); free(idx);
    return best_k;
}
