/* Cohort scale (issue 20): ssm template (a template file for per-subject runs), ssm gram (one
   shard of the K x K Gram matrix of shapes aligned to a fixed reference) and ssm model --merge
   (the model from every shard), ssm model --reference (the same model in one process).

   Sharding. The K shapes (in the order given, the same list for every shard) are cut into P
   contiguous blocks; shard I holds block I in memory and the Gram entries of the block pairs
   (I, (I + d) mod P), d = 0 .. floor(P / 2) (for even P the pair at d = P / 2 only when I < P / 2),
   so every pair of blocks is computed by exactly one shard and every shard does about the same
   work. Alignment: every shape is aligned (similarity, ssm_align) to one fixed reference shape,
   so a shape's aligned form depends on nothing else and shards never talk to each other. The
   merge fills the K x K Gram, solves it for the kept modes (ssm_gram_finish_top, or every mode:
   ssm_gram_finish), then streams every shape once more to accumulate the modes
   (ssm_modes_add_shape). Memory: a shard (4 B^2 + B 3N + 3N) doubles, B = ceil(K / P); the merge
   K^2 + K M + (M + 2) 3N doubles and the solver's workspace (Gram, coefficients, modes).
   GPA across shards: ssm gram --mean-pass writes a shard with block I's sums only (aligned
   shapes, RMS radii), ssm model --merge-mean the next reference (ssm_gpa's update); passes repeat
   until the mean stops moving, then the Gram shards are built against it (docs/scale.md).

   Shard file (little-endian; CRC-32 of shape_io.h over every byte before it at the end):
     "SKGRAM\n\x1a" | u32 version (2; 1 is read by --merge) | u32 flags (bit 0: mean pass) | u64 K, N, P, I | u32 crc of the reference's 3N
     doubles | u32 crc of the whole input list | u64 length + reference path | f64 reference[3N] |
     u64 first shape index, count of block I | per shape: u64 length + path, u32 crc of its 3N
     doubles as read | f64 sum over block I of (aligned - reference)[3N] | (version 2) f64 sum of
     the block's RMS radii | u64 pairs (0 for a mean pass) | per pair:
     u64 J, f64 entries (rows block I, columns block J) | u32 crc. */
#define _POSIX_C_SOURCE 200809L
#define _XOPEN_SOURCE 700   /* realpath */
#include "cli.h"
#include "shape_io.h"
#include "ssm_pca.h"
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define NEED_ARG(opt) do { if (a + 1 >= argc) { fprintf(stderr, "ssm: %s needs a value\n", opt); goto usage; } } while (0)

/* ---- template files ------------------------------------------------------------------------ */

static const char tmpl_magic[] = "shapekit-template 1\n";

/* CRC-32 and size of a whole file; -1 when it cannot be read. */
static int file_crc(const char *path, uint32_t *crc, uint64_t *size)
{
    unsigned char buf[65536];
    size_t n;
    FILE *f = fopen(path, "rb");
    *crc = 0; *size = 0;
    if (!f) return -1;
    while ((n = fread(buf, 1, sizeof buf, f)) > 0) { *crc = sio_crc32(*crc, buf, n); *size += n; }
    n = (size_t)ferror(f);
    fclose(f);
    return n ? -1 : 0;
}

int cli_template_file_write(const char *path, const char *source, const char *canon, size_t K)
{
    char *rp = realpath(source, NULL), tmp[4200], err[300];
    uint32_t crc;
    uint64_t size;
    FILE *f;
    if (!rp || file_crc(rp, &crc, &size)) { fprintf(stderr, "ssm template: %s: cannot read\n", source); free(rp); return -1; }
    if (!(f = cli_atomic_open(path, tmp, sizeof tmp, err, sizeof err))) { fprintf(stderr, "ssm template: %s: %s\n", path, err); free(rp); return -1; }
    fprintf(f, "%ssource %s\nsource_bytes %llu\nsource_crc32 %08lx\ninputs %lu\noptions %s\n", tmpl_magic, rp,
            (unsigned long long)size, (unsigned long)crc, (unsigned long)K, canon);
    if (cli_atomic_commit(f, tmp, path, err, sizeof err)) { fprintf(stderr, "ssm template: %s: %s\n", path, err); free(rp); return -1; }
    cli_progress("ssm template: %s (of %lu inputs) -> %s\n", source, (unsigned long)K, path);
    printf("{\"template\": "); cli_json_string(stdout, path);
    printf(", \"source\": "); cli_json_string(stdout, rp);
    printf(", \"inputs\": %lu}\n", (unsigned long)K);
    free(rp);
    return 0;
}

int cli_template_file_is(const char *path)
{
    char line[32];
    FILE *f = fopen(path, "rb");
    size_t n;
    if (!f) return 0;
    n = fread(line, 1, sizeof tmpl_magic - 1, f);
    fclose(f);
    return n == sizeof tmpl_magic - 1 && !memcmp(line, tmpl_magic, n);
}

/* the value of "key " on its own line of txt into out (n bytes); -1 when absent or too long */
static int tmpl_field(const char *txt, const char *key, char *out, size_t n)
{
    const char *p = txt, *e;
    size_t kl = strlen(key);
    for (; p && *p; p = strchr(p, '\n'), p = p ? p + 1 : NULL)
        if (!strncmp(p, key, kl) && p[kl] == ' ') {
            p += kl + 1;
            e = strchr(p, '\n');
            if (!e || (size_t)(e - p) >= n) return -1;
            memcpy(out, p, (size_t)(e - p));
            out[e - p] = 0;
            return 0;
        }
    return -1;
}

int cli_template_file_read(const char *path, char *source, size_t sn, char *canon, size_t cn)
{
    char txt[8192], v[64];
    size_t n;
    uint32_t crc;
    uint64_t size;
    FILE *f = fopen(path, "rb");
    if (!f) { fprintf(stderr, "ssm correspond: --template %s: %s\n", path, strerror(errno)); return -1; }
    n = fread(txt, 1, sizeof txt - 1, f);
    fclose(f);
    txt[n] = 0;
    if (strncmp(txt, tmpl_magic, sizeof tmpl_magic - 1) || tmpl_field(txt, "source", source, sn) ||
        tmpl_field(txt, "options", canon, cn) || tmpl_field(txt, "source_crc32", v, sizeof v)) {
        fprintf(stderr, "ssm correspond: --template %s: not a complete template file of ssm template (rerun ssm template)\n", path);
        return -1;
    }
    if (file_crc(source, &crc, &size)) {
        fprintf(stderr, "ssm correspond: --template %s: its input %s cannot be read\n", path, source);
        return -1;
    }
    if (strtoul(v, NULL, 16) != (unsigned long)crc) {
        fprintf(stderr, "ssm correspond: --template %s: its input %s changed since ssm template chose it (CRC-32 %08lx, recorded %s)\n",
                path, source, (unsigned long)crc, v);
        return -1;
    }
    return 0;
}

/* ssm template: ssm correspond's first pass and choice, the rest not run. The per-subject work
   goes to a directory next to T, removed after. */
int cmd_template(int argc, char **argv)
{
    char work[4200], **av = (char **)calloc((size_t)argc + 1, sizeof(char *));
    const char *out = NULL;
    int a, rc;
    struct stat st;
    if (!av) return CLI_EFAIL;
    for (a = 0; a < argc; a++) {
        av[a] = argv[a];
        if (!strcmp(argv[a], "--out") && a + 1 < argc) { out = argv[a + 1]; av[a + 1] = work; av[a] = argv[a]; a++; }
    }
    if (!out) { free(av); return cli_correspond_run(argc, argv, "-"); }   /* its usage */
    if (stat(out, &st) == 0 && S_ISDIR(st.st_mode)) { fprintf(stderr, "ssm template: --out %s is a directory; T is a file\n", out); free(av); return CLI_EUSAGE; }
    snprintf(work, sizeof work, "%s.work.%ld", out, (long)getpid());
    rc = cli_correspond_run(argc, av, out);
    {   /* the work directory holds only the workers' leftovers (none on success) */
        char cmd[4400];
        snprintf(cmd, sizeof cmd, "rm -rf '%s'", work);
        if (!strchr(work, '\'') && system(cmd) != 0) cli_progress("ssm template: could not remove %s\n", work);
    }
    free(av);
    return rc;
}

/* ---- shards ---------------------------------------------------------------------------------- */

#define GRAM_BATCH 32   /* shapes of the paired block held at once */

static const unsigned char gram_magic[8] = {'S', 'K', 'G', 'R', 'A', 'M', '\n', 0x1A};

/* block b of P over K shapes: [b0, b0 + nb) */
static void block_range(size_t K, size_t P, size_t b, size_t *b0, size_t *nb)
{
    size_t s = b * K / P, e = (b + 1) * K / P;
    *b0 = s; *nb = e - s;
}

/* the blocks J shard I pairs with, in order; returns their count */
static size_t block_pairs(size_t P, size_t I, size_t *J)
{
    size_t d, n = 0;
    for (d = 0; d <= P / 2; d++) {
        if (d > 0 && 2 * d == P && I >= P / 2) continue;
        J[n++] = (I + d) % P;
    }
    return n;
}

/* writer with a running CRC, buffered (sio_crc32 builds its table on every call: one call per
   64 KiB, not per number) */
typedef struct wr { FILE *f; uint32_t crc; int bad; size_t n; unsigned char buf[65536]; } wr;
static void wr_flush(wr *w)
{
    if (!w->n) return;
    w->crc = sio_crc32(w->crc, w->buf, w->n);
    if (!w->bad && fwrite(w->buf, 1, w->n, w->f) != w->n) w->bad = 1;
    w->n = 0;
}
static void wr_bytes(wr *w, const void *p, size_t n)
{
    const unsigned char *q = (const unsigned char *)p;
    while (n) {
        size_t k = sizeof w->buf - w->n < n ? sizeof w->buf - w->n : n;
        memcpy(w->buf + w->n, q, k);
        w->n += k; q += k; n -= k;
        if (w->n == sizeof w->buf) wr_flush(w);
    }
}
static void wr_u32(wr *w, uint32_t v) { unsigned char b[4]; int k; for (k = 0; k < 4; k++) b[k] = (unsigned char)(v >> (8 * k)); wr_bytes(w, b, 4); }
static void wr_u64(wr *w, uint64_t v) { unsigned char b[8]; int k; for (k = 0; k < 8; k++) b[k] = (unsigned char)(v >> (8 * k)); wr_bytes(w, b, 8); }
static void wr_f64s(wr *w, const double *v, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++) { uint64_t u; memcpy(&u, &v[i], 8); wr_u64(w, u); }
}
static void wr_str(wr *w, const char *s) { size_t n = strlen(s); wr_u64(w, n); wr_bytes(w, s, n); }

/* reader over a whole file in memory */
typedef struct rd { const unsigned char *p; size_t n, at; int bad; } rd;
static const unsigned char *rd_take(rd *r, size_t n)
{
    const unsigned char *q;
    if (r->bad || n > r->n - r->at) { r->bad = 1; return NULL; }
    q = r->p + r->at; r->at += n;
    return q;
}
static uint64_t rd_u64(rd *r) { const unsigned char *q = rd_take(r, 8); uint64_t v = 0; int k; if (q) for (k = 7; k >= 0; k--) v = (v << 8) | q[k]; return v; }
static uint32_t rd_u32(rd *r) { const unsigned char *q = rd_take(r, 4); uint32_t v = 0; int k; if (q) for (k = 3; k >= 0; k--) v = (v << 8) | q[k]; return v; }
static void rd_f64s(rd *r, double *v, size_t n) { size_t i; for (i = 0; i < n; i++) { uint64_t u = rd_u64(r); memcpy(&v[i], &u, 8); } }

static uint32_t crc_doubles(const double *v, size_t n)
{
    unsigned char b[4096];
    uint32_t c = 0;
    size_t i, k = 0;
    for (i = 0; i < n; i++) {
        uint64_t u;
        int j;
        memcpy(&u, &v[i], 8);
        for (j = 0; j < 8; j++) b[k++] = (unsigned char)(u >> (8 * j));
        if (k == sizeof b || i + 1 == n) { c = sio_crc32(c, b, k); k = 0; }
    }
    return c;
}

static uint32_t crc_list(char **files, size_t K)
{
    uint32_t c = 0;
    size_t i;
    for (i = 0; i < K; i++) { c = sio_crc32(c, files[i], strlen(files[i])); c = sio_crc32(c, "\n", 1); }
    return c;
}

/* One shape read (3N doubles into x, N checked), its CRC as read, and aligned to ref in place. */
static int load_aligned(const char *cmd, const char *path, const double *ref, size_t N, double *x, uint32_t *crc, double *rms)
{
    double *X = NULL;
    size_t n = 0;
    ssm_transform xf;
    ssm_result r;
    char *f = (char *)path;
    if (cli_load_shapes(cmd, 1, &f, &X, &n, NULL, NULL)) return -1;
    if (n != N) { fprintf(stderr, "ssm %s: %s: has %lu points, the reference %lu\n", cmd, path, (unsigned long)n, (unsigned long)N); free(X); return -1; }
    if (crc) *crc = crc_doubles(X, 3 * N);
    if (rms) {   /* the RMS radius about its centroid, as read: GPA's size target (ssm_pca.h's ssm__gpa_core) */
        double c[3] = {0, 0, 0}, s2 = 0;
        size_t i;
        int k;
        for (i = 0; i < N; i++) for (k = 0; k < 3; k++) c[k] += X[3 * i + k];
        for (k = 0; k < 3; k++) c[k] /= (double)N;
        for (i = 0; i < N; i++) for (k = 0; k < 3; k++) s2 += (X[3 * i + k] - c[k]) * (X[3 * i + k] - c[k]);
        *rms = sqrt(s2 / (double)N);
    }
    r = ssm_align(&xf, X, ref, N, SSM_ALIGN_SIMILARITY);
    if (r != SSM_OK) { fprintf(stderr, "ssm %s: %s: alignment to the reference: %s\n", cmd, path, ssm_result_string(r)); free(X); return -1; }
    ssm_transform_apply(&xf, x, X, N);
    free(X);
    return 0;
}

/* Inputs: the positional arguments, the lines of --list FILE, or both (list first); directories of
   ssm correspond stand for the files of their qc.json (cli_expand_dirs). */
static int gather_inputs(const char *cmd, const char *list, int nf, char **pos, char ***files, int *n, char ***owned, size_t *nowned,
                         char **listbuf)
{
    char *txt = NULL, **v;
    size_t cnt = 0, len = 0, i;
    int k = 0;
    *listbuf = NULL;
    if (list) {
        FILE *f = fopen(list, "rb");
        long L;
        if (!f) { fprintf(stderr, "ssm %s: --list %s: %s\n", cmd, list, strerror(errno)); return -1; }
        if (fseek(f, 0, SEEK_END) || (L = ftell(f)) < 0 || fseek(f, 0, SEEK_SET) || !(txt = (char *)malloc((size_t)L + 1)) ||
            fread(txt, 1, (size_t)L, f) != (size_t)L) { fclose(f); free(txt); fprintf(stderr, "ssm %s: --list %s: cannot read\n", cmd, list); return -1; }
        fclose(f);
        txt[L] = 0; len = (size_t)L;
        for (i = 0; i < len; i++) if (txt[i] == '\n') cnt++;
        cnt++;
    }
    v = (char **)malloc(sizeof(char *) * (cnt + (size_t)nf + 1));
    if (!v) { free(txt); fprintf(stderr, "ssm %s: out of memory\n", cmd); return -1; }
    if (txt) {
        char *p = txt;
        while (*p) {
            char *e = strchr(p, '\n');
            if (e) *e = 0;
            if (*p && *p != '#') v[k++] = p;
            if (!e) break;
            p = e + 1;
        }
    }
    for (i = 0; i < (size_t)nf; i++) v[k++] = pos[i];
    v[k] = NULL;
    if (cli_expand_dirs(cmd, &k, &v, owned, nowned)) { free(txt); return -1; }
    *files = v; *n = k; *listbuf = txt;
    return 0;
}

int cmd_gram(int argc, char **argv)
{
    const char *out = NULL, *refpath = NULL, *list = NULL, *block = NULL;
    char **pos = (char **)calloc((size_t)argc + 1, sizeof(char *)), **files = NULL, **owned = NULL, *listbuf = NULL, tmp[4200], err[300];
    size_t nowned = 0, K, N = 0, P = 1, I = 0, D, b0, nb, J[64], np, p, i, j;
    int a, nf = 0, n = 0, rc = CLI_EFAIL, mean_pass = 0;
    double *ref = NULL, *XI = NULL, *x = NULL, *sum = NULL, *gs = NULL, rad = 0, radsum = 0;
    uint32_t *crcs = NULL;
    void *gst = NULL;
    FILE *f = NULL;
    wr *wp = (wr *)malloc(sizeof(wr));
    if (!pos || !wp) { free(pos); free(wp); return CLI_EFAIL; }
    for (a = 0; a < argc; a++) {
        if (!strcmp(argv[a], "--quiet")) continue;
        else if (!strcmp(argv[a], "--out")) { NEED_ARG("--out"); out = argv[++a]; }
        else if (!strcmp(argv[a], "--reference")) { NEED_ARG("--reference"); refpath = argv[++a]; }
        else if (!strcmp(argv[a], "--list")) { NEED_ARG("--list"); list = argv[++a]; }
        else if (!strcmp(argv[a], "--block")) { NEED_ARG("--block"); block = argv[++a]; }
        else if (!strcmp(argv[a], "--mean-pass")) mean_pass = 1;
        else if (!strcmp(argv[a], "--help")) goto usage;
        else if (argv[a][0] == '-' && argv[a][1]) { fprintf(stderr, "ssm gram: unknown option %s\n", argv[a]); goto usage; }
        else pos[nf++] = argv[a];
    }
    if (block) {   /* I/P, checked after the parse */
        char *e;
        unsigned long bi, bp;
        errno = 0;
        bi = strtoul(block, &e, 10);
        if (errno || *e != '/' || block[0] == '-' || block[0] == '/') goto badblock;
        bp = strtoul(e + 1, &e, 10);
        if (errno || *e || bp < 1 || bp > 4096 || bi >= bp) goto badblock;
        I = bi; P = bp;
    }
    if (!out || !refpath) { fprintf(stderr, "ssm gram: --reference MESH and --out SHARD are required\n"); goto usage; }
    if (gather_inputs("gram", list, nf, pos, &files, &n, &owned, &nowned, &listbuf)) goto done;
    K = (size_t)n;
    if (K < (P > 1 ? P : 1) || K < 2) { fprintf(stderr, "ssm gram: %lu shapes for %lu blocks; needs at least 2 shapes and one per block\n", (unsigned long)K, (unsigned long)P); goto usage; }
    {
        char *rp = (char *)refpath;
        if (cli_check_file("gram", "--reference", refpath) || cli_load_shapes("gram", 1, &rp, &ref, &N, NULL, NULL)) goto done;
    }
    D = 3 * N;
    block_range(K, P, I, &b0, &nb);
    np = mean_pass ? 0 : block_pairs(P, I, J);
    XI = (double *)malloc(sizeof(double) * D * nb);
    x = (double *)malloc(sizeof(double) * D * GRAM_BATCH);
    sum = (double *)calloc(D, sizeof(double));
    crcs = (uint32_t *)malloc(sizeof(uint32_t) * nb);
    if (!XI || !x || !sum || !crcs) { fprintf(stderr, "ssm gram: out of memory\n"); goto done; }
    cli_progress("ssm gram: block %lu/%lu: shapes %lu..%lu of %lu, %lu block pairs, %lu points\n", (unsigned long)I, (unsigned long)P,
                 (unsigned long)b0, (unsigned long)(b0 + nb - 1), (unsigned long)K, (unsigned long)np, (unsigned long)N);
    for (i = 0; i < nb; i++) {
        if (load_aligned("gram", files[b0 + i], ref, N, XI + D * i, &crcs[i], &rad)) goto done;
        radsum += rad;
        for (j = 0; j < D; j++) sum[j] += XI[D * i + j] - ref[j];
    }
    if (!(f = cli_atomic_open(out, tmp, sizeof tmp, err, sizeof err))) { fprintf(stderr, "ssm gram: %s: %s\n", out, err); goto done; }
    wp->f = f; wp->crc = 0; wp->bad = 0; wp->n = 0;
    wr_bytes(wp, gram_magic, 8); wr_u32(wp, 2); wr_u32(wp, mean_pass ? 1u : 0u);
    wr_u64(wp, K); wr_u64(wp, N); wr_u64(wp, P); wr_u64(wp, I);
    wr_u32(wp, crc_doubles(ref, D)); wr_u32(wp, crc_list(files, K));
    wr_str(wp, refpath); wr_f64s(wp, ref, D);
    wr_u64(wp, b0); wr_u64(wp, nb);
    for (i = 0; i < nb; i++) { wr_str(wp, files[b0 + i]); wr_u32(wp, crcs[i]); }
    wr_f64s(wp, sum, D);
    wr_f64s(wp, &radsum, 1);
    wr_u64(wp, np);
    for (p = 0; p < np; p++) {
        size_t c0, nc, ng, gsz;
        ssm_gram g;
        ssm_result r;
        block_range(K, P, J[p], &c0, &nc);
        ng = J[p] == I ? nb : nb + nc;
        /* a local Gram over block I (rows 0..nb-1) and block J (rows nb..), one shape of J at a time */
        gsz = ssm_gram_storage_size(ng, nb > GRAM_BATCH ? nb : GRAM_BATCH);
        free(gst);
        gst = malloc(gsz);
        if (!gst) { fprintf(stderr, "ssm gram: out of memory (%lu bytes)\n", (unsigned long)gsz); goto done; }
        r = ssm_gram_init(&g, ng, D, ref, nb > GRAM_BATCH ? nb : GRAM_BATCH, gst, gsz);
        if (r == SSM_OK && J[p] == I) r = ssm_gram_add(&g, XI, 0, nb, D, XI, 0, nb, D, 0, D);
        for (j = 0; r == SSM_OK && J[p] != I && j < nc; j += GRAM_BATCH) {   /* block J in batches: the tiles reuse block I */
            size_t q, nq = nc - j < GRAM_BATCH ? nc - j : GRAM_BATCH;
            for (q = 0; q < nq; q++) if (load_aligned("gram", files[c0 + j + q], ref, N, x + D * q, NULL, NULL)) goto done;
            r = ssm_gram_add(&g, XI, 0, nb, D, x, nb + j, nq, D, 0, D);
        }
        if (r != SSM_OK) { fprintf(stderr, "ssm gram: %s\n", ssm_result_string(r)); goto done; }
        wr_u64(wp, J[p]);
        gs = g.g;
        for (i = 0; i < nb; i++) wr_f64s(wp, gs + i * ng + (J[p] == I ? 0 : nb), J[p] == I ? nb : nc);
        cli_progress("ssm gram: block pair (%lu, %lu) done\n", (unsigned long)I, (unsigned long)J[p]);
    }
    wr_flush(wp);
    {
        uint32_t c = wp->crc;
        wr_u32(wp, c);
        wr_flush(wp);
    }
    if (wp->bad) { fprintf(stderr, "ssm gram: %s: write failed: %s\n", tmp, strerror(errno)); cli_atomic_abort(f, tmp); f = NULL; goto done; }
    if (cli_atomic_commit(f, tmp, out, err, sizeof err)) { f = NULL; fprintf(stderr, "ssm gram: %s: %s\n", out, err); goto done; }
    f = NULL;
    printf("{\"shard\": "); cli_json_string(stdout, out);
    printf(", \"kind\": \"%s\"", mean_pass ? "mean" : "gram");
    printf(", \"block\": %lu, \"blocks\": %lu, \"shapes\": %lu, \"block_shapes\": %lu, \"points\": %lu, \"block_pairs\": %lu}\n", (unsigned long)I,
           (unsigned long)P, (unsigned long)K, (unsigned long)nb, (unsigned long)N, (unsigned long)np);
    rc = CLI_OK;
    goto done;
badblock:
    fprintf(stderr, "ssm gram: --block expects I/P with 0 <= I < P <= 4096 (shard I of P), got '%s'\n", block);
usage:
    fprintf(stderr, "usage: ssm gram --reference MESH [--block I/P] [--list FILE] [--mean-pass] --out SHARD SHAPE...\n"
                    "       shard I of P (default 0/1: all) of the K x K Gram matrix of the SHAPEs (corresponded meshes, or\n"
                    "       directories of ssm correspond; --list: one path a line, before them), each aligned (similarity)\n"
                    "       to MESH; every shard takes the same list; the model of all shards: ssm model's merge (its usage).\n"
                    "       --mean-pass: only block I's sums (aligned shapes, sizes), for one pass of a sharded GPA (ssm model's\n"
                    "       mean merge makes the next reference from such shards; docs/scale.md).\n");
    rc = CLI_EUSAGE;
done:
    if (f) cli_atomic_abort(f, tmp);
    free(pos); free(files); free(listbuf); cli_expand_free(owned, nowned);
    free(ref); free(XI); free(x); free(sum); free(crcs); free(gst); free(wp);
    return rc;
}

/* ---- merge ----------------------------------------------------------------------------------- */

typedef struct shard_hdr {
    size_t K, N, P, I, b0, nb;
    uint32_t ref_crc, list_crc, version, flags;   /* flags bit 0: a mean-pass shard (no Gram entries) */
    double radsum;                                /* sum of the block's RMS radii (version 2), else -1 */
    char **paths, *refpath;
    uint32_t *crcs;
} shard_hdr;

static void shard_hdr_free(shard_hdr *h)
{
    size_t i;
    for (i = 0; h->paths && i < h->nb; i++) free(h->paths[i]);
    free(h->paths); free(h->crcs); free(h->refpath);
    memset(h, 0, sizeof *h);
}

/* reads one shard: its header into h (paths, CRCs kept), the reference (when ref != NULL: compared
   with it, else allocated into *refout), its sum added to sum, its Gram blocks into G (K x K, when
   not NULL). -1 after a message naming the shard. */
static int shard_read(const char *path, shard_hdr *h, double **refout, const double *ref, double *sum, double *G)
{
    unsigned char *buf = NULL;
    size_t len = 0, i, j, D, np, p, J[64], nj, Jexp;
    long L;
    FILE *f = fopen(path, "rb");
    rd r;
    double *tmp = NULL;
    const char *why = NULL;
    memset(h, 0, sizeof *h);
    if (!f) { fprintf(stderr, "ssm model: shard %s: %s\n", path, strerror(errno)); return -1; }
    if (fseek(f, 0, SEEK_END) || (L = ftell(f)) < 0 || fseek(f, 0, SEEK_SET)) { fclose(f); fprintf(stderr, "ssm model: shard %s: cannot read\n", path); return -1; }
    len = (size_t)L;
    buf = (unsigned char *)malloc(len ? len : 1);
    if (!buf || fread(buf, 1, len, f) != len) { fclose(f); free(buf); fprintf(stderr, "ssm model: shard %s: cannot read\n", path); return -1; }
    fclose(f);
    r.p = buf; r.n = len; r.at = 0; r.bad = 0;
    if (len < 16 || memcmp(buf, gram_magic, 8)) { why = "not a shard of ssm gram"; goto bad; }
    {
        uint32_t stored, c;
        if (len < 12) { why = "truncated"; goto bad; }
        stored = (uint32_t)buf[len - 4] | (uint32_t)buf[len - 3] << 8 | (uint32_t)buf[len - 2] << 16 | (uint32_t)buf[len - 1] << 24;
        c = sio_crc32(0, buf, len - 4);
        if (c != stored) { why = "checksum mismatch (truncated or corrupt; rerun its ssm gram)"; goto bad; }
        r.n = len - 4;
    }
    rd_take(&r, 8);
    h->version = rd_u32(&r);
    if (h->version != 1 && h->version != 2) { why = "unknown shard version"; goto bad; }
    h->flags = rd_u32(&r);
    if (h->flags > (h->version == 2 ? 1u : 0u)) { why = "unknown shard flags"; goto bad; }
    h->K = (size_t)rd_u64(&r); h->N = (size_t)rd_u64(&r); h->P = (size_t)rd_u64(&r); h->I = (size_t)rd_u64(&r);
    h->ref_crc = rd_u32(&r); h->list_crc = rd_u32(&r);
    if (r.bad || h->K < 2 || h->N == 0 || h->P == 0 || h->P > 4096 || h->I >= h->P || h->K < h->P || h->N > len / 24) { why = "malformed header"; goto bad; }
    D = 3 * h->N;
    {
        size_t sl = (size_t)rd_u64(&r);
        const unsigned char *sp = rd_take(&r, sl);
        if (!sp || !(h->refpath = (char *)malloc(sl + 1))) { why = "malformed"; goto bad; }
        memcpy(h->refpath, sp, sl); h->refpath[sl] = 0;
    }
    tmp = (double *)malloc(sizeof(double) * D);
    if (!tmp) { why = "out of memory"; goto bad; }
    rd_f64s(&r, tmp, D);
    if (r.bad) { why = "malformed"; goto bad; }
    if (ref) {
        if (memcmp(tmp, ref, sizeof(double) * D)) { why = "was built against another reference than the first shard (rerun it with the same --reference)"; goto bad; }
    } else { *refout = tmp; tmp = NULL; }
    h->b0 = (size_t)rd_u64(&r); h->nb = (size_t)rd_u64(&r);
    {
        size_t e0, en;
        block_range(h->K, h->P, h->I, &e0, &en);
        if (h->b0 != e0 || h->nb != en) { why = "malformed block range"; goto bad; }
    }
    h->paths = (char **)calloc(h->nb, sizeof(char *));
    h->crcs = (uint32_t *)malloc(sizeof(uint32_t) * h->nb);
    if (!h->paths || !h->crcs) { why = "out of memory"; goto bad; }
    for (i = 0; i < h->nb; i++) {
        size_t sl = (size_t)rd_u64(&r);
        const unsigned char *s = rd_take(&r, sl);
        if (!s || !(h->paths[i] = (char *)malloc(sl + 1))) { why = "malformed"; goto bad; }
        memcpy(h->paths[i], s, sl); h->paths[i][sl] = 0;
        h->crcs[i] = rd_u32(&r);
    }
    free(tmp);
    tmp = (double *)malloc(sizeof(double) * D);
    if (!tmp) { why = "out of memory"; goto bad; }
    rd_f64s(&r, tmp, D);
    if (sum) for (i = 0; i < D; i++) sum[i] += tmp[i];
    h->radsum = -1;
    if (h->version == 2) rd_f64s(&r, &h->radsum, 1);
    np = (size_t)rd_u64(&r);
    nj = (h->flags & 1) ? 0 : block_pairs(h->P, h->I, J);
    if (r.bad || np != nj) { why = "malformed block-pair list"; goto bad; }
    for (p = 0; p < np; p++) {
        size_t c0, nc;
        Jexp = (size_t)rd_u64(&r);
        if (Jexp != J[p]) { why = "malformed block-pair list"; goto bad; }
        block_range(h->K, h->P, Jexp, &c0, &nc);
        if (r.bad || (r.n - r.at) / 8 / (h->nb ? h->nb : 1) < nc) { why = "truncated"; goto bad; }
        for (i = 0; i < h->nb; i++)
            for (j = 0; j < nc; j++) {
                uint64_t u = rd_u64(&r);
                double v;
                memcpy(&v, &u, 8);
                if (G) { G[(h->b0 + i) * h->K + c0 + j] = v; G[(c0 + j) * h->K + h->b0 + i] = v; }
            }
    }
    if (r.bad || r.at != r.n) { why = "malformed (extra or missing bytes)"; goto bad; }
    free(tmp); free(buf);
    return 0;
bad:
    fprintf(stderr, "ssm model: shard %s: %s\n", path, why);
    free(tmp); free(buf); shard_hdr_free(h);
    return -1;
}

static void fix_sign(double *v, size_t n)
{
    size_t i, best = 0;
    double bv = -1.0;
    for (i = 0; i < n; ++i) if (fabs(v[i]) > bv) { bv = fabs(v[i]); best = i; }
    if (v[best] < 0) for (i = 0; i < n; ++i) v[i] = -v[i];
}

/* the model m saved to out (atomically) and its summary line on stdout */
static int save_model(ssm_model *m, const char *out, size_t K, const char *how)
{
    size_t bytes = ssm_model_save_size(m), written = 0;
    void *buf = bytes ? malloc(bytes) : NULL;
    char err[300];
    ssm_result r;
    if (!buf) { fprintf(stderr, "ssm model: out of memory\n"); return -1; }
    r = ssm_model_save_mem(m, buf, bytes, &written);
    if (r != SSM_OK) { fprintf(stderr, "ssm model: %s: %s\n", out, ssm_result_string(r)); free(buf); return -1; }
    if (cli_write_atomic(out, buf, written, err, sizeof err)) { fprintf(stderr, "ssm model: %s: %s\n", out, err); free(buf); return -1; }
    free(buf);
    cli_progress("ssm model: %lu shapes, %lu points, %lu modes (%s) -> %s\n", (unsigned long)K, (unsigned long)m->n_points,
                 (unsigned long)m->n_modes, how, out);
    printf("{\"model\": "); cli_json_string(stdout, out);
    printf(", \"shapes\": %lu, \"points\": %lu, \"modes\": %lu, \"alignment\": \"%s\"}\n", (unsigned long)K, (unsigned long)m->n_points,
           (unsigned long)m->n_modes, how);
    return 0;
}

/* ssm model --merge-mean: one pass of generalised Procrustes over the shards (ssm_pca.h's
   ssm__gpa_core, one iteration): the mean of the shapes aligned to the shards' reference,
   centred and scaled to the shapes' average RMS radius, written as a mesh (the reference's
   triangles when it can be read) for the next pass's --reference. "moved": |new - reference| /
   |new|, GPA's convergence measure (ssm_gpa stops below 1e-10). */
static int merge_mean_write(const char *out, const shard_hdr *H, char **pos, size_t nf, const double *ref, size_t K, size_t N)
{
    size_t D = 3 * N, s, i, k;
    double *sum = (double *)calloc(D, sizeof(double)), *m = (double *)malloc(sizeof(double) * D), c[3] = {0, 0, 0}, s2 = 0, rs = 0, dd = 0, nn = 0, f;
    sio_mesh mesh, refm;
    sio_error e;
    int rc = -1;
    memset(&refm, 0, sizeof refm);
    if (!sum || !m) { fprintf(stderr, "ssm model: out of memory\n"); goto done; }
    for (s = 0; s < nf; s++) {
        shard_hdr h2;
        if (shard_read(pos[s], &h2, NULL, ref, sum, NULL)) goto done;
        shard_hdr_free(&h2);
        rs += H[s].radsum;
    }
    for (i = 0; i < D; i++) m[i] = ref[i] + sum[i] / (double)K;
    for (i = 0; i < N; i++) for (k = 0; k < 3; k++) c[k] += m[3 * i + k];
    for (k = 0; k < 3; k++) c[k] /= (double)N;
    for (i = 0; i < N; i++) for (k = 0; k < 3; k++) { m[3 * i + k] -= c[k]; s2 += m[3 * i + k] * m[3 * i + k]; }
    if (!(s2 > 0) || !(rs > 0)) { fprintf(stderr, "ssm model: the mean shape is degenerate (all points coincide)\n"); goto done; }
    f = (rs / (double)K) / sqrt(s2 / (double)N);
    for (i = 0; i < D; i++) { m[i] *= f; dd += (m[i] - ref[i]) * (m[i] - ref[i]); nn += m[i] * m[i]; }
    memset(&mesh, 0, sizeof mesh);
    mesh.nv = N; mesh.v = m;
    memset(&e, 0, sizeof e);
    if (H[0].refpath && sio_read_mesh_file(&refm, H[0].refpath, &e) == SIO_OK && refm.nv == N) { mesh.nt = refm.nt; mesh.t = refm.t; }
    memset(&e, 0, sizeof e);
    if (sio_write_mesh_file(out, &mesh, SIO_AUTO, &e) != SIO_OK) { fprintf(stderr, "ssm model: %s: %s\n", out, e.msg); goto done; }
    cli_progress("ssm model: the mean of %lu shapes (%lu shards) -> %s; moved %.3g relative from the reference\n", (unsigned long)K,
                 (unsigned long)nf, out, sqrt(dd / nn));
    printf("{\"mean\": "); cli_json_string(stdout, out);
    printf(", \"shapes\": %lu, \"points\": %lu, \"moved\": %.6g, \"rms_radius\": %.10g}\n", (unsigned long)K, (unsigned long)N, sqrt(dd / nn), rs / (double)K);
    rc = 0;
done:
    sio_mesh_free(&refm);
    free(sum); free(m);
    return rc;
}

/* The merged Gram's kept modes: coef (K x keep, allocated), var, M (modes solved), keep, tot (the
   trace). eigen: 0 auto, 1 partial (ssm_gram_finish_top: only the modes kept, O(K^2 b) per
   product), 2 dense (ssm_gram_finish: every mode, O(K^3)). auto = partial when the solver's block
   is at most K / 8. frac > 0: the variance rule (the partial solve doubles its modes until the
   fraction is reached). A partial solve that does not converge falls back to the dense one. */
static int merge_solve(double *G, size_t K, size_t D, const double *ref, size_t count, double frac, int eigen,
                       double **coef, double **var, size_t *M, size_t *keep, double *tot)
{
    size_t cap = K - 1 < D ? K - 1 : D, nw = count ? (count < cap ? count : cap) : (cap < 16 ? cap : 16);
    ssm_gram g;
    ssm_result r;
    memset(&g, 0, sizeof g);
    g.n_shapes = K; g.dim = D; g.g = G; g.ref = ref;
    *coef = NULL; *var = NULL; *M = 0; *keep = 0;
    while (eigen != 2) {
        ssm_eigen_top_params ep;
        ssm_eigen_top_info info;
        size_t wsb;
        void *ws;
        memset(&ep, 0, sizeof ep);
        /* 1000x below the library's default (measured: 6 rounds at K = 10^3 and 10^4, residuals 5e-16 and 9e-16 of the
           largest eigenvalue; the modes then within 2e-12 of the dense solve at 10^3, where 1e-13 left 2e-10 in the last
           kept mode); 60 rounds at most (about 2 CPU min at K = 10^4), then a result within the library's default (1e-12)
           is kept with a note, anything worse solved densely */
        ep.tol = 1e-15;
        ep.max_iter = 60;
        if (eigen == 0 && (nw + (nw / 2 > 16 ? nw / 2 : 16)) * 8 > K) break;   /* small K: the dense solve is as fast */
        wsb = ssm_gram_finish_top_workspace_size(K, nw, &ep);
        free(*coef); free(*var);
        *coef = (double *)malloc(sizeof(double) * K * nw);
        *var = (double *)malloc(sizeof(double) * nw);
        ws = wsb ? malloc(wsb) : NULL;
        if (!*coef || !*var || !ws) { free(ws); fprintf(stderr, "ssm model: out of memory (K = %lu)\n", (unsigned long)K); return -1; }
        r = ssm_gram_finish_top(&g, *coef, *var, nw, M, tot, &ep, &info, ws, wsb);
        free(ws);
        if (r == SSM_ERR_NOCONVERGE && info.residual <= 1e-12) {
            fprintf(stderr, "ssm model: note: the partial eigen-solve stopped at %d rounds with residual %.2g of the largest eigenvalue "
                            "(asked 1e-15; kept, eigenvector error estimate %.2g)\n", info.rounds, info.residual, info.vector_error);
            r = SSM_OK;
        }
        if (r == SSM_ERR_NOCONVERGE) {
            cli_progress("ssm model: the partial eigen-solve did not converge in %d rounds (residual %.2g of the largest eigenvalue); "
                         "solving the whole Gram instead\n", info.rounds, info.residual);
            break;
        }
        if (r != SSM_OK) { cli_shapes_error("model", r == SSM_ERR_DEGENERATE, ssm_result_string(r), K); return -1; }
        cli_progress("ssm model: partial eigen-solve: %lu modes in %d rounds (%lu vector products), residual %.2g of the largest "
                     "eigenvalue, eigenvector error estimate %.2g\n", (unsigned long)*M, info.rounds, (unsigned long)info.products,
                     info.residual, info.vector_error);
        if (count) { *keep = *M; return 0; }
        *keep = ssm_modes_for_variance(*var, *M, *tot, frac);
        {
            double s = 0;
            size_t i, j;
            for (j = 0; j < *M; j++) s += (*var)[j];
            if (*keep < *M || s >= frac * *tot * (1.0 - 1e-12) || *M < nw || nw >= cap) {
                for (i = 0; i < K; i++) for (j = 0; j < *keep; j++) (*coef)[i * *keep + j] = (*coef)[i * *M + j];
                return 0;
            }
        }
        nw = 2 * nw < cap ? 2 * nw : cap;   /* the fraction needs more modes */
        if (eigen == 0 && (nw + (nw / 2 > 16 ? nw / 2 : 16)) * 8 > K) break;
    }
    free(*coef); free(*var);
    *coef = (double *)malloc(sizeof(double) * K * cap);
    *var = (double *)malloc(sizeof(double) * cap);
    {
        double *work = (double *)malloc(sizeof(double) * 3 * K);
        if (!*coef || !*var || !work) { free(work); fprintf(stderr, "ssm model: out of memory (K = %lu)\n", (unsigned long)K); return -1; }
        r = ssm_gram_finish(&g, *coef, *var, 0, M, tot, work);
        free(work);
    }
    if (r != SSM_OK) { cli_shapes_error("model", r == SSM_ERR_DEGENERATE, ssm_result_string(r), K); return -1; }
    *keep = count ? (count < *M ? count : *M) : ssm_modes_for_variance(*var, *M, *tot, frac);
    if (*keep == 0) *keep = 1;
    if (*keep < *M) {   /* coef rows compacted to the kept modes */
        size_t i, j;
        for (i = 0; i < K; i++) for (j = 0; j < *keep; j++) (*coef)[i * *keep + j] = (*coef)[i * *M + j];
    }
    return 0;
}

/* ssm model --merge SHARD... | --reference R SHAPE... [--modes M | --variance F] --out MODEL */
int cli_model_merge(int argc, char **argv)
{
    const char *out = NULL, *refpath = NULL, *list = NULL;
    char **pos = (char **)calloc((size_t)argc + 1, sizeof(char *)), **files = NULL, **owned = NULL, *listbuf = NULL;
    size_t count = 0, nowned = 0, K = 0, N = 0, D, P = 0, i, j, s, M = 0, keep;
    double frac = 0.98, *ref = NULL, *sum = NULL, *G = NULL, *coef = NULL, *work = NULL, *modes = NULL, *var = NULL, *x = NULL, *mean = NULL, tot = 0;
    int a, nf = 0, merge = 0, have_frac = 0, rc = CLI_EFAIL, n = 0, eigen = 0, merge_mean = 0, eigen_given = 0;
    shard_hdr *H = NULL;
    ssm_model m;
    memset(&m, 0, sizeof m);
    if (!pos) return CLI_EFAIL;
    for (a = 0; a < argc; a++) {
        if (!strcmp(argv[a], "--quiet")) continue;
        else if (!strcmp(argv[a], "--merge")) merge = 1;
        else if (!strcmp(argv[a], "--merge-mean")) merge = merge_mean = 1;
        else if (!strcmp(argv[a], "--eigen")) {
            NEED_ARG("--eigen");
            a++;
            if (!strcmp(argv[a], "auto")) eigen = 0; else if (!strcmp(argv[a], "partial")) eigen = 1; else if (!strcmp(argv[a], "dense")) eigen = 2;
            else { fprintf(stderr, "ssm model: --eigen expects auto|partial|dense, got '%s'\n", argv[a]); goto usage; }
            eigen_given = 1;
        }
        else if (!strcmp(argv[a], "--out")) { NEED_ARG("--out"); out = argv[++a]; }
        else if (!strcmp(argv[a], "--reference")) { NEED_ARG("--reference"); refpath = argv[++a]; }
        else if (!strcmp(argv[a], "--list")) { NEED_ARG("--list"); list = argv[++a]; }
        else if (!strcmp(argv[a], "--modes")) { NEED_ARG("--modes"); if (cli_parse_size("--modes", argv[++a], &count, 1, 1000000)) goto usage; }
        else if (!strcmp(argv[a], "--variance")) { NEED_ARG("--variance"); if (cli_parse_double("--variance", argv[++a], &frac) || frac <= 0 || frac > 1) { fprintf(stderr, "ssm model: --variance expects a fraction in (0, 1], got '%s'\n", argv[a]); goto usage; } have_frac = 1; }
        else if (!strcmp(argv[a], "--help")) goto usage;
        else if (argv[a][0] == '-' && argv[a][1]) { fprintf(stderr, "ssm model: unknown option %s (with --merge or --reference)\n", argv[a]); goto usage; }
        else pos[nf++] = argv[a];
    }
    if (count && have_frac) { fprintf(stderr, "ssm model: --modes and --variance both choose the number of modes; give one\n"); goto usage; }
    if (!out) { fprintf(stderr, "ssm model: --out MODEL is required\n"); goto usage; }
    if (merge && (refpath || list)) { fprintf(stderr, "ssm model: --merge takes shards only (their reference and shapes are recorded in them)\n"); goto usage; }
    if (merge_mean && (count || have_frac || eigen_given)) { fprintf(stderr, "ssm model: --merge-mean makes a mean shape: no --modes, --variance or --eigen\n"); goto usage; }
    if (!merge && eigen_given) { fprintf(stderr, "ssm model: --eigen goes with --merge\n"); goto usage; }
    if (!merge && !refpath) { fprintf(stderr, "ssm model: --list goes with --reference MESH\n"); goto usage; }
    if (!merge) {
        /* one process: every shape aligned to the reference, then the PCA of ssm_model_fit */
        double *X;
        ssm_fit_params fp;
        ssm_result r;
        char *rp = (char *)refpath;
        if (gather_inputs("model", list, nf, pos, &files, &n, &owned, &nowned, &listbuf)) goto done;
        K = (size_t)n;
        if (K < 2) { fprintf(stderr, "ssm model: needs at least 2 shapes, got %lu\n", (unsigned long)K); goto usage; }
        if (cli_check_file("model", "--reference", refpath) || cli_load_shapes("model", 1, &rp, &ref, &N, NULL, NULL)) goto done;
        D = 3 * N;
        X = (double *)malloc(sizeof(double) * D * K);
        if (!X) { fprintf(stderr, "ssm model: out of memory\n"); goto done; }
        for (i = 0; i < K; i++) if (load_aligned("model", files[i], ref, N, X + D * i, NULL, NULL)) { free(X); goto done; }
        memset(&fp, 0, sizeof fp);
        fp.align = SSM_ALIGN_NONE;
        if (count) { fp.mode_rule = SSM_MODES_COUNT; fp.n_modes = count; } else { fp.mode_rule = SSM_MODES_VARIANCE; fp.variance_fraction = frac; }
        r = ssm_model_fit(&m, NULL, NULL, X, K, N, &fp, NULL);
        free(X);
        if (r != SSM_OK) { cli_shapes_error("model", r == SSM_ERR_DEGENERATE, ssm_result_string(r), K); goto done; }
        m.align = SSM_ALIGN_SIMILARITY;   /* new shapes are aligned to the mean as these were to the reference */
        rc = save_model(&m, out, K, "similarity to a fixed reference") ? CLI_EFAIL : CLI_OK;
        goto done;
    }
    if (nf < 1) { fprintf(stderr, "ssm model: --merge needs the shard files\n"); goto usage; }
    H = (shard_hdr *)calloc((size_t)nf, sizeof *H);
    if (!H) { fprintf(stderr, "ssm model: out of memory\n"); goto done; }
    /* headers first (every shard checked before the big allocations), then the blocks */
    for (s = 0; s < (size_t)nf; s++) {
        if (shard_read(pos[s], &H[s], &ref, s ? ref : NULL, NULL, NULL)) goto done;
        if (s == 0) { K = H[0].K; N = H[0].N; P = H[0].P; }
        else if (H[s].K != K || H[s].N != N || H[s].P != P || H[s].list_crc != H[0].list_crc || H[s].ref_crc != H[0].ref_crc) {
            fprintf(stderr, "ssm model: shard %s: belongs to another run than %s (%lu shapes, %lu points, %lu blocks, input list CRC %08lx; "
                            "the first: %lu, %lu, %lu, %08lx)\n", pos[s], pos[0], (unsigned long)H[s].K, (unsigned long)H[s].N,
                    (unsigned long)H[s].P, (unsigned long)H[s].list_crc, (unsigned long)K, (unsigned long)N, (unsigned long)P,
                    (unsigned long)H[0].list_crc);
            goto done;
        }
        for (j = 0; j < s; j++)
            if (H[j].I == H[s].I) { fprintf(stderr, "ssm model: shards %s and %s are both block %lu/%lu\n", pos[j], pos[s], (unsigned long)H[s].I, (unsigned long)P); goto done; }
    }
    if ((size_t)nf != P) {
        for (i = 0; i < P; i++) {
            for (s = 0; s < (size_t)nf && H[s].I != i; s++) {}
            if (s == (size_t)nf) fprintf(stderr, "ssm model: block %lu/%lu is missing (no shard given holds it): rerun `ssm gram --block %lu/%lu ...` for it\n",
                                         (unsigned long)i, (unsigned long)P, (unsigned long)i, (unsigned long)P);
        }
        fprintf(stderr, "ssm model: %d of %lu shards given; nothing written\n", nf, (unsigned long)P);
        goto done;
    }
    for (s = 0; s < (size_t)nf; s++) {
        if (!merge_mean && (H[s].flags & 1)) {
            fprintf(stderr, "ssm model: shard %s: is a mean-pass shard (ssm gram --mean-pass): the model needs the Gram shards; "
                            "its next reference: ssm model --merge-mean\n", pos[s]);
            goto done;
        }
        if (merge_mean && H[s].version < 2) {
            fprintf(stderr, "ssm model: shard %s: a version 1 shard holds no shape sizes; rerun its ssm gram\n", pos[s]);
            goto done;
        }
    }
    D = 3 * N;
    if (merge_mean) { rc = merge_mean_write(out, H, pos, (size_t)nf, ref, K, N) ? CLI_EFAIL : CLI_OK; goto done; }
    if (K > 200000) { fprintf(stderr, "ssm model: %lu shapes: the K x K Gram would not fit\n", (unsigned long)K); goto done; }
    G = (double *)malloc(sizeof(double) * K * K);
    sum = (double *)calloc(D, sizeof(double));
    if (!G || !sum) { fprintf(stderr, "ssm model: out of memory (K = %lu)\n", (unsigned long)K); goto done; }
    for (s = 0; s < (size_t)nf; s++) {
        shard_hdr h2;
        if (shard_read(pos[s], &h2, NULL, ref, sum, G)) goto done;
        shard_hdr_free(&h2);
    }
    if (merge_solve(G, K, D, ref, count, frac, eigen, &coef, &var, &M, &keep, &tot)) goto done;
    free(G); G = NULL;
    modes = (double *)calloc(keep * D, sizeof(double));
    x = (double *)malloc(sizeof(double) * D);
    mean = (double *)malloc(sizeof(double) * D);
    if (!modes || !x || !mean) { fprintf(stderr, "ssm model: out of memory\n"); goto done; }
    cli_progress("ssm model: %lu shards merged, %lu shapes, %lu modes kept; the modes pass over the shapes\n", (unsigned long)P, (unsigned long)K, (unsigned long)keep);
    for (s = 0; s < (size_t)nf; s++)
        for (i = 0; i < H[s].nb; i++) {
            uint32_t c;
            if (load_aligned("model", H[s].paths[i], ref, N, x, &c, NULL)) { fprintf(stderr, "ssm model: (shape %lu of shard %s)\n", (unsigned long)(H[s].b0 + i), pos[s]); goto done; }
            if (c != H[s].crcs[i]) {
                fprintf(stderr, "ssm model: %s changed since shard %s read it (CRC-32 of its points %08lx, recorded %08lx); rerun that shard\n",
                        H[s].paths[i], pos[s], (unsigned long)c, (unsigned long)H[s].crcs[i]);
                goto done;
            }
            ssm_modes_add_shape(modes, NULL, coef, keep, H[s].b0 + i, x, ref, D);
        }
    for (j = 0; j < keep; j++) fix_sign(modes + j * D, D);
    for (i = 0; i < D; i++) mean[i] = ref[i] + sum[i] / (double)K;
    if (ssm_model_from_arrays(&m, N, keep, mean, modes, var, K, tot) != SSM_OK) { fprintf(stderr, "ssm model: cannot make the model\n"); goto done; }
    m.align = SSM_ALIGN_SIMILARITY;
    if (save_model(&m, out, K, "similarity to a fixed reference, merged shards")) goto done;
    memset(&m, 0, sizeof m);   /* wrapped arrays, freed below */
    rc = CLI_OK;
    goto done;
usage:
    fprintf(stderr, "usage: ssm model --merge [--modes M | --variance F] [--eigen auto|partial|dense] --out MODEL SHARD...\n"
                    "       (the shards of ssm gram, every block once; --eigen: the kept modes only (partial) or every mode of the\n"
                    "       K x K Gram (dense); auto: partial when K is at least 8x the solver's block, about 8 (M + 16))\n"
                    "       ssm model --merge-mean --out MEAN.vtk SHARD...   (one pass of a sharded GPA: the mean of the shapes aligned\n"
                    "       to the shards' reference, centred and scaled as ssm model's GPA, for the next --reference)\n"
                    "       ssm model --reference MESH [--list FILE] [--modes M | --variance F] --out MODEL SHAPE...\n"
                    "       (the same model in one process: every shape aligned to MESH by a similarity, then PCA)\n");
    rc = CLI_EUSAGE;
done:
    if (m.owned_) ssm_model_free(&m);
    for (s = 0; H && s < (size_t)nf; s++) shard_hdr_free(&H[s]);
    free(H); free(pos); free(files); free(listbuf); cli_expand_free(owned, nowned);
    free(ref); free(sum); free(G); free(coef); free(work); free(modes); free(var); free(x); free(mean);
    return rc;
}
