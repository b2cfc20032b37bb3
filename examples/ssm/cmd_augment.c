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
#include <stdlib.h>
#include <string.h>

enum { AUG_CCBD = 0, AUG_NRM = 1 };

static const char *aug_method_name(int m) { return m == AUG_NRM ? "nrm" : "ccbd"; }

static int aug_parse_method(const char *s, int *m)
{
    if (!strcmp(s, "ccbd")) *m = AUG_CCBD;
    else if (!strcmp(s, "nrm")) *m = AUG_NRM;
    else return -1;
    return 0;
}

static void aug_usage(void)
{
    fprintf(stderr, "usage: ssm augment --method ccbd|nrm --count N [--seed S] [--handles H] [--format vtk|ply|...]\n"
                    "                   --out DIR SHAPE...   (corresponded meshes, one connectivity)\n"
                    "       ccbd: random constrained cage moves (Laplacian of the handle graph, random stiffness), bounded\n"
                    "             biharmonic weights; nrm: random smooth normal displacements (the seed's baseline).\n"
                    "       Every candidate passes a plausibility filter (no flipped, degenerate or self-intersecting\n"
                    "       triangles, bounded strain). Writes DIR/aug_NNNN.<fmt> and DIR/augment.json (source of each,\n"
                    "       rejections by reason). Same seed, same bytes. Then: ssm eval --augment DIR SHAPE...\n");
}

int cmd_augment(int argc, char **argv)
{
    const char *out = NULL, *fmt = "vtk";
    int a, nf = 0, method = -1, rc = CLI_EFAIL;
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
    if (!files) { fprintf(stderr, "ssm augment: out of memory\n"); return CLI_EFAIL; }
    for (a = 0; a < argc; a++) {
        if (!strcmp(argv[a], "--quiet")) continue;
        else if (!strcmp(argv[a], "--help")) { aug_usage(); free(files); return CLI_OK; }
        else if (!strcmp(argv[a], "--method") && a + 1 < argc) {
            if (aug_parse_method(argv[++a], &method)) { fprintf(stderr, "ssm augment: --method expects ccbd|nrm, got '%s'\n", argv[a]); goto usage; }
        }
        else if (!strcmp(argv[a], "--out") && a + 1 < argc) out = argv[++a];
        else if (!strcmp(argv[a], "--format") && a + 1 < argc) fmt = argv[++a];
        else if (!strcmp(argv[a], "--count") && a + 1 < argc) { if (cli_parse_size("--count", argv[++a], &count, 1, 100000)) goto usage; }
        else if (!strcmp(argv[a], "--handles") && a + 1 < argc) { if (cli_parse_size("--handles", argv[++a], &handles, 2, 100000)) goto usage; }
        else if (!strcmp(argv[a], "--seed") && a + 1 < argc) { if (cli_parse_u64("--seed", argv[++a], &seed)) goto usage; }
        else if (argv[a][0] == '-' && argv[a][1]) { fprintf(stderr, "ssm augment: unknown or incomplete option %s\n", argv[a]); goto usage; }
        else files[nf++] = argv[a];
    }
    if (method < 0 || !out || !count || nf < 1) { fprintf(stderr, "ssm augment: --method, --count, --out and at least one SHAPE are required\n"); goto usage; }
    snprintf(ext, sizeof ext, ".%s", fmt);
    { char probe[32]; snprintf(probe, sizeof probe, "x%s", ext);
      if (sio_format_from_path(probe) == SIO_AUTO) { fprintf(stderr, "ssm augment: unknown --format %s\n", fmt); goto usage; } }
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
    cli_progress("ssm augment: %s, %lu shapes of %lu points, base %s, %lu instances, seed %llu\n", aug_method_name(method),
                 (unsigned long)K, (unsigned long)N, files[base], (unsigned long)count, (unsigned long long)seed);
    r = ccbd_augment(G, count, source, &rep, X + 3 * N * base, N, tris, nt, X, K, &ap, NULL);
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
    fprintf(js, "{\n  \"method\": \"%s\",\n  \"seed\": %llu,\n  \"requested\": %lu,\n  \"accepted\": %lu,\n  \"attempts\": %lu,\n",
            aug_method_name(method), (unsigned long long)seed, (unsigned long)count, (unsigned long)rep.accepted, (unsigned long)rep.attempts);
    fprintf(js, "  \"base\": "); cli_json_string(js, files[base]);
    fprintf(js, ",\n  \"rejected\": {");
    for (i = 1; i < CCBD_REJECT_COUNT; i++) {
        fprintf(js, "%s", i > 1 ? ", " : "");
        cli_json_string(js, ccbd_reject_string((int)i));
        fprintf(js, ": %lu", (unsigned long)rep.rejected[i]);
    }
    fprintf(js, "},\n  \"inputs\": [");
    for (i = 0; i < K; i++) { fprintf(js, "%s", i ? ", " : ""); cli_json_string(js, files[i]); }
    fprintf(js, "],\n  \"outputs\": [\n");
    for (i = 0; i < rep.accepted && i < count; i++) {
        snprintf(name, sizeof name, "aug_%04lu%s", (unsigned long)i, ext);
        fprintf(js, "    {\"file\": \"%s\", \"source\": ", name);
        cli_json_string(js, files[source[i] < K ? source[i] : 0]);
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
    free(files); free(X); free(G); free(tris); free(source); free(ok);
    return rc;
}

/* The artificial shapes `ssm augment` wrote into dir, in their order, from dir/augment.json's
   "outputs" (so stale files from another run are not taken). */
int cli_augment_files(const char *dir, char ***paths, size_t *n)
{
    char path[4200], *buf = NULL, *p;
    FILE *f;
    long len;
    size_t cap = 0;
    *paths = NULL; *n = 0;
    if (cli_join(path, sizeof path, dir, "augment", ".json") || !(f = fopen(path, "rb"))) {
        fprintf(stderr, "ssm eval: --augment %s: no augment.json there (made by ssm augment)\n", dir);
        return -1;
    }
    if (fseek(f, 0, SEEK_END) || (len = ftell(f)) < 0 || fseek(f, 0, SEEK_SET) || !(buf = (char *)malloc((size_t)len + 1)) ||
        fread(buf, 1, (size_t)len, f) != (size_t)len) {
        fclose(f); free(buf);
        fprintf(stderr, "ssm eval: %s: cannot read\n", path);
        return -1;
    }
    fclose(f);
    buf[len] = 0;
    p = strstr(buf, "\"outputs\"");
    while (p && (p = strstr(p, "\"file\": \"")) != NULL) {
        char *q, **t, full[4200];
        p += 9;
        q = strchr(p, '"');
        if (!q) break;
        *q = 0;
        if (strchr(p, '/') || strchr(p, '\\') || !*p || cli_join(full, sizeof full, dir, p, "")) {
            fprintf(stderr, "ssm eval: %s: bad output name '%s'\n", path, p);
            goto fail;
        }
        if (*n == cap) {
            cap = cap ? 2 * cap : 64;
            t = (char **)realloc(*paths, cap * sizeof *t);
            if (!t) goto oom;
            *paths = t;
        }
        if (!((*paths)[*n] = strdup(full))) goto oom;
        (*n)++;
        p = q + 1;
    }
    free(buf);
    if (!*n) { fprintf(stderr, "ssm eval: %s: lists no artificial shape\n", path); cli_augment_files_free(*paths, *n); *paths = NULL; return -1; }
    return 0;
oom:
    fprintf(stderr, "ssm eval: out of memory\n");
fail:
    free(buf);
    cli_augment_files_free(*paths, *n);
    *paths = NULL; *n = 0;
    return -1;
}

void cli_augment_files_free(char **paths, size_t n)
{
    size_t i;
    for (i = 0; paths && i < n; i++) free(paths[i]);
    free(paths);
}
