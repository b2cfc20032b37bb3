/* ssm augment: artificial training shapes in the inputs' correspondence (issue 14). ccbd: random
   constrained cage moves blended by bounded biharmonic weights; nrm: random smooth normal
   displacements (ccbd.h); both through ccbd.h's plausibility filter, every rejection counted
   by its reason in DIR/augment.json. */
#define _POSIX_C_SOURCE 200809L
#include "cli.h"
#include "jobs.h"
#define CCBD_IMPLEMENTATION
#include "ccbd.h"
#include "shape_io.h"
#include "ssm_pca.h"
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

enum { AUG_CCBD = 0, AUG_NRM = 1, AUG_PCAFEM = 2, AUG_COVEDIT = 3 };
static const char *const aug_names[4] = {"ccbd", "nrm", "pcafem", "covedit"};

static const char *aug_method_name(int m) { return aug_names[m >= 0 && m < 4 ? m : 0]; }

static int aug_parse_method(const char *s, int *m)
{
    int i;
    for (i = 0; i < 4; i++) if (!strcmp(s, aug_names[i])) { *m = i; return 0; }
    return -1;
}

/* The model-side baselines (ssm_pca.h): a model whose covariance is the sample covariance plus a
   smooth one (PCA-FEM: vibration modes of the mean, Cootes & Taylor 1995; covariance editing: a
   Gaussian locality kernel), sampled b ~ N(0, lambda); every draw goes through ccbd.h's
   plausibility filter against the model's mean, as the ccbd and nrm instances do. Instances are
   in the model's (GPA) frame. */
static int aug_model_side(int method, double *G, size_t count, uint32_t *source, ccbd_report *rep,
                          const double *X, size_t K, size_t N, const uint32_t *tris, size_t nt, uint64_t seed, int no_filter)
{
    ssm_model m;
    ssm_result r;
    ccbd_model cm;
    ccbd_model_params mp;
    ssm_rng rng;
    size_t att, max_att = 20 * count + 100;
    double *mean = NULL, *b = NULL;
    int rc = -1;
    memset(&m, 0, sizeof m); memset(&cm, 0, sizeof cm); memset(&mp, 0, sizeof mp);
    if (method == AUG_PCAFEM) {
        ssm_pcafem_params pp;
        memset(&pp, 0, sizeof pp);
        r = ssm_model_fit_pcafem(&m, X, K, N, &pp, NULL);
    } else {
        ssm_covedit_params cp;
        memset(&cp, 0, sizeof cp);
        r = ssm_model_fit_covedit(&m, X, K, N, &cp, NULL);
    }
    if (r != SSM_OK) { fprintf(stderr, "ssm augment: %s model: %s\n", aug_method_name(method), ssm_result_string(r)); return -1; }
    mean = (double *)malloc(sizeof(double) * 3 * N);
    b = (double *)malloc(sizeof(double) * (m.n_modes ? m.n_modes : 1));
    if (!mean || !b) { fprintf(stderr, "ssm augment: out of memory\n"); goto done; }
    memcpy(mean, m.mean, sizeof(double) * 3 * N);
    mp.topology_only = 1;
    if (ccbd_model_create(&cm, mean, N, tris, nt, &mp, NULL) != CCBD_OK) { fprintf(stderr, "ssm augment: the mean shape is not a closed manifold mesh\n"); goto done; }
    ssm_rng_seed(&rng, seed);
    for (att = 0; att < max_att && rep->accepted < count; att++) {
        double *g = G + 3 * N * rep->accepted;
        int reason = 0;
        rep->attempts++;
        if ((r = ssm_sample(&m, g, b, m.n_modes, SSM_SAMPLE_GAUSSIAN, &rng)) != SSM_OK) {
            fprintf(stderr, "ssm augment: sampling the %s model: %s\n", aug_method_name(method), ssm_result_string(r));
            goto done;
        }
        if (!no_filter && ccbd_check(&cm, &reason, g, mean, NULL, NULL) != CCBD_OK) { fprintf(stderr, "ssm augment: the filter failed\n"); goto done; }
        if (reason) { if (reason > 0 && reason < CCBD_REJECT_COUNT) rep->rejected[reason]++; continue; }
        source[rep->accepted++] = (uint32_t)K;   /* from the model, not from one shape */
    }
    rc = 0;
done:
    ssm_model_free(&m);
    ccbd_model_free(&cm);
    free(mean); free(b);
    return rc;
}

static void aug_usage(void)
{
    fprintf(stderr, "usage: ssm augment --method ccbd|nrm|pcafem|covedit --count N [--seed S] [--handles H] [--no-filter]\n"
                    "                   [--format vtk|ply|...]\n"
                    "                   --out DIR SHAPE...   (corresponded meshes, one connectivity)\n"
                    "       ccbd: random constrained cage moves (Laplacian of the handle graph, random stiffness), bounded\n"
                    "             biharmonic weights; nrm: random smooth normal displacements; pcafem (PCA + vibration modes of\n"
                    "             the mean, Cootes & Taylor) and covedit (covariance + a locality kernel): samples of the edited\n"
                    "             model, in its aligned frame (the seed's baselines).\n"
                    "       Every candidate passes a plausibility filter (no flipped, degenerate or self-intersecting\n"
                    "       triangles, bounded strain; --no-filter: none). Writes DIR/aug_NNNN.<fmt> and DIR/augment.json (source of each,\n"
                    "       rejections by reason). Same seed, same bytes. Then: `ssm eval --augment DIR SHAPE...`\n");
}

int cmd_augment(int argc, char **argv)
{
    const char *out = NULL, *fmt = "vtk";
    int a, nf = 0, method = -1, rc = CLI_EFAIL, no_filter = 0;
    size_t count = 0, handles = 0, N = 0, nt = 0, K, i, base;
    uint64_t seed = 0;
    char **files = (char **)calloc((size_t)argc + 1, sizeof(char *)), ext[16], path[4200], tmp[4300], name[64];
    double *X = NULL, *G = NULL;
    uint32_t *tris = NULL, *source = NULL;
    int *ok = NULL;
    ccbd_augment_params ap;
    ccbd_report rep;
    ccbd_result r;
    FILE *js = NULL;
    cli_run_files rf;
    int begun = 0;
    memset(&rf, 0, sizeof rf);
    if (!files) { fprintf(stderr, "ssm augment: out of memory\n"); return CLI_EFAIL; }
    for (a = 0; a < argc; a++) {
        if (!strcmp(argv[a], "--quiet")) continue;
        else if (!strcmp(argv[a], "--help")) { aug_usage(); free(files); return CLI_OK; }
        else if (!strcmp(argv[a], "--method") && a + 1 < argc) {
            if (aug_parse_method(argv[++a], &method)) { fprintf(stderr, "ssm augment: --method expects ccbd|nrm|pcafem|covedit, got '%s'\n", argv[a]); goto usage; }
        }
        else if (!strcmp(argv[a], "--out") && a + 1 < argc) out = argv[++a];
        else if (!strcmp(argv[a], "--no-filter")) no_filter = 1;
        else if (!strcmp(argv[a], "--format") && a + 1 < argc) fmt = argv[++a];
        else if (!strcmp(argv[a], "--count") && a + 1 < argc) { if (cli_parse_size("--count", argv[++a], &count, 1, 100000)) goto usage; }
        else if (!strcmp(argv[a], "--handles") && a + 1 < argc) { if (cli_parse_size("--handles", argv[++a], &handles, 2, 100000)) goto usage; }
        else if (!strcmp(argv[a], "--seed") && a + 1 < argc) { if (cli_parse_u64("--seed", argv[++a], &seed)) goto usage; }
        else if (argv[a][0] == '-' && argv[a][1]) { fprintf(stderr, "ssm augment: unknown or incomplete option %s\n", argv[a]); goto usage; }
        else files[nf++] = argv[a];
    }
    if (method < 0 || !out || !count || nf < 1) { fprintf(stderr, "ssm augment: --method, --count, --out and at least one SHAPE are required\n"); goto usage; }
    if (cli_format_ext("augment", fmt, ext, sizeof ext)) goto usage;
    /* an earlier run's aug_* files (any format) and augment.json become <file>.stale: what this run
       does not write again (fewer instances, a failed run) is then not taken by DIR/aug_*.vtk or
       ssm eval DIR; the ones written again lose their .stale copy (cli_outputs_end) */
    cli_outputs_begin_prefix("augment", out, "aug_", "augment.json", &rf);
    begun = 1;
    if (cli_load_shapes("augment", nf, files, &X, &N, &tris, &nt)) goto done;
    if (!tris || !nt) { fprintf(stderr, "ssm augment: %s: needs triangles (a surface mesh)\n", files[0]); goto done; }
    K = (size_t)nf;
    ok = (int *)malloc(K * sizeof *ok);
    G = (double *)malloc(sizeof(double) * 3 * N * count);
    source = (uint32_t *)malloc(sizeof(uint32_t) * count);
    if (!ok || !G || !source) { fprintf(stderr, "ssm augment: out of memory\n"); goto done; }
    for (i = 0; i < K; i++) ok[i] = 1;
    /* the cage and weights live on the input nearest the mean: a real surface of the population */
    base = K > 2 ? cli_nearest_to_mean(X, K, N, ok) : 0;
    if (base >= K) base = 0;
    memset(&ap, 0, sizeof ap);
    memset(&rep, 0, sizeof rep);
    ap.method = method == AUG_NRM ? CCBD_METHOD_NRM : CCBD_METHOD_CCBD;
    ap.model.n_handles = handles;
    ap.gen.seed = seed;
    if (no_filter) ap.gen.filter.flags = CCBD_FILTER_OFF;
    cli_progress("ssm augment: %s, %lu shapes of %lu points, base %s, %lu instances, seed %llu\n", aug_method_name(method),
                 (unsigned long)K, (unsigned long)N, files[base], (unsigned long)count, (unsigned long long)seed);
    if (method == AUG_PCAFEM || method == AUG_COVEDIT) {
        if (K < 2) { fprintf(stderr, "ssm augment: --method %s needs at least 2 shapes\n", aug_method_name(method)); goto done; }
        if (aug_model_side(method, G, count, source, &rep, X, K, N, tris, nt, seed, no_filter)) goto done;
        r = CCBD_OK;
    } else r = ccbd_augment(G, count, source, &rep, X + 3 * N * base, N, tris, nt, X, K, &ap, NULL);
    if (r != CCBD_OK && !(r == CCBD_ERR_NOCONVERGE && rep.accepted > 0)) {
        fprintf(stderr, "ssm augment: %s: %s\n", files[base], ccbd_result_string(r));
        goto done;
    }
    if (cli_mkdirs(out)) { fprintf(stderr, "ssm augment: %s: cannot create directory\n", out); goto done; }
    for (i = 0; i < rep.accepted && i < count; i++) {
        snprintf(name, sizeof name, "aug_%04lu", (unsigned long)i);
        if (cli_join(path, sizeof path, out, name, ext) || cli_write_surface("augment", path, G + 3 * N * i, N, tris, nt)) goto done;
    }
    if (cli_join(path, sizeof path, out, "augment", ".json")) goto done;
    snprintf(tmp, sizeof tmp, "%s.tmp", path);
    js = fopen(tmp, "w");
    if (!js) { fprintf(stderr, "ssm augment: %s: cannot write\n", tmp); goto done; }
    fprintf(js, "{\n  \"method\": \"%s\",\n  \"filter\": %s,\n  \"seed\": %llu,\n  \"requested\": %lu,\n  \"accepted\": %lu,\n  \"attempts\": %lu,\n",
            aug_method_name(method), no_filter ? "false" : "true", (unsigned long long)seed, (unsigned long)count, (unsigned long)rep.accepted, (unsigned long)rep.attempts);
    fprintf(js, "  \"base\": "); cli_json_string(js, files[base]);
    fprintf(js, ",\n  \"rejected\": {");
    for (i = 1; i < CCBD_REJECT_COUNT; i++) {
        fprintf(js, "%s", i > 1 ? ", " : "");
        cli_json_string(js, ccbd_reject_string((int)i));
        fprintf(js, ": %lu", (unsigned long)rep.rejected[i]);
    }
    fprintf(js, "},\n  \"inputs\": [");
    for (i = 0; i < K; i++) { fprintf(js, "%s", i ? ", " : ""); cli_json_string(js, files[i]); }
    fprintf(js, "],\n  ");
    {   /* the manifest (cli_manifest_list): the files of this run, which ssm eval DIR takes */
        size_t nw = rep.accepted < count ? rep.accepted : count;
        char **written = (char **)calloc(nw + 1, sizeof *written);
        if (!written) { fprintf(stderr, "ssm augment: out of memory\n"); goto done; }
        for (i = 0; i < nw; i++) {
            snprintf(name, sizeof name, "aug_%04lu%s", (unsigned long)i, ext);
            if (!(written[i] = strdup(name))) break;
        }
        if (i < nw) { cli_names_free(written, nw); fprintf(stderr, "ssm augment: out of memory\n"); goto done; }
        cli_write_manifest_list(js, out, written, nw);
        cli_names_free(written, nw);
    }
    fprintf(js, ",\n  \"outputs\": [\n");
    for (i = 0; i < rep.accepted && i < count; i++) {
        snprintf(name, sizeof name, "aug_%04lu%s", (unsigned long)i, ext);
        fprintf(js, "    {\"file\": \"%s\", \"source\": ", name);
        if (source[i] < K) cli_json_string(js, files[source[i]]);
        else fprintf(js, "\"the %s model\"", aug_method_name(method));
        fprintf(js, "}%s\n", i + 1 < rep.accepted && i + 1 < count ? "," : "");
    }
    fprintf(js, "  ]\n}\n");
    if (fclose(js) != 0 || rename(tmp, path) != 0) { js = NULL; fprintf(stderr, "ssm augment: %s: cannot write\n", path); goto done; }
    js = NULL;
    if (rep.accepted < count) {
        fprintf(stderr, "ssm augment: only %lu of %lu instances passed the filter in %lu attempts (see %s)\n",
                (unsigned long)rep.accepted, (unsigned long)count, (unsigned long)rep.attempts, path);
        goto done;
    }
    printf("%lu %s instances in %s (%lu attempts)\n", (unsigned long)rep.accepted, aug_method_name(method), out, (unsigned long)rep.attempts);
    rc = CLI_OK;
    goto done;
usage:
    aug_usage();
    rc = CLI_EUSAGE;
done:
    if (js) { fclose(js); remove(tmp); }
    if (begun && cli_outputs_end("augment", &rf) && rc == CLI_OK) rc = CLI_EFAIL;
    free(files); free(X); free(G); free(tris); free(source); free(ok);
    return rc;
}

/* The artificial shapes `ssm augment` wrote into dir, in their order, from dir/augment.json's
   "outputs" (so stale files from another run are not taken), and the input each was made from
   (NULL when it was sampled from a model). */
static char *aug_json_string(char **p, const char *key)
{
    char *q = strstr(*p, key), *e;
    if (!q) return NULL;
    q += strlen(key);
    e = strchr(q, '"');
    if (!e) return NULL;
    *e = 0;
    *p = e + 1;
    return q;
}

int cli_augment_files(const char *dir, char ***paths, char ***sources, size_t *n)
{
    char path[4200], *buf = NULL, *p, *end;
    size_t cap = 0, len;
    struct stat st;
    *paths = NULL; *sources = NULL; *n = 0;
    if (cli_join(path, sizeof path, dir, "augment", ".json") || stat(path, &st) != 0) {
        fprintf(stderr, "ssm eval: --augment %s: no augment.json there (made by ssm augment)\n", dir);
        return -1;
    }
    if (!(buf = cli_read_text_file(path, &len))) { fprintf(stderr, "ssm eval: %s: cannot read\n", path); return -1; }
    p = strstr(buf, "\"outputs\"");
    while (p && (end = strchr(p, '}')) != NULL) {
        char *name, *src, full[4200], **t, **u;
        *end = 0;
        name = aug_json_string(&p, "\"file\": \"");
        if (!name) break;
        src = strstr(p, "\"source\": \"the ") ? NULL : aug_json_string(&p, "\"source\": \"");
        if (strchr(name, '/') || strchr(name, '\\') || !*name || cli_join(full, sizeof full, dir, name, "")) {
            fprintf(stderr, "ssm eval: %s: bad output name '%s'\n", path, name);
            goto fail;
        }
        if (*n == cap) {
            cap = cap ? 2 * cap : 64;
            t = (char **)realloc(*paths, cap * sizeof *t);
            if (!t) goto oom;
            *paths = t;
            u = (char **)realloc(*sources, cap * sizeof *u);
            if (!u) goto oom;
            *sources = u;
        }
        (*paths)[*n] = strdup(full);
        (*sources)[*n] = src ? strdup(src) : NULL;
        if (!(*paths)[*n] || (src && !(*sources)[*n])) { free((*paths)[*n]); free((*sources)[*n]); goto oom; }
        (*n)++;
        p = end + 1;
    }
    free(buf);
    if (!*n) { fprintf(stderr, "ssm eval: %s: lists no artificial shape\n", path); return -1; }
    return 0;
oom:
    fprintf(stderr, "ssm eval: out of memory\n");
fail:
    free(buf);
    cli_augment_files_free(*paths, *n);
    cli_augment_files_free(*sources, *n);
    *paths = NULL; *sources = NULL; *n = 0;
    return -1;
}

void cli_augment_files_free(char **paths, size_t n)
{
    size_t i;
    for (i = 0; paths && i < n; i++) free(paths[i]);
    free(paths);
}
