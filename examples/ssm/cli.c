/* Shared helpers of the ssm tool. */
#define _POSIX_C_SOURCE 200809L
#define _XOPEN_SOURCE 700   /* realpath */
#ifdef __linux__
#define _DEFAULT_SOURCE     /* madvise, MADV_HUGEPAGE */
#endif
#include "cli.h"
#include "shape_io.h"
#include "gmm_reg.h"
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>
#ifdef __linux__
#include <sys/mman.h>
#endif
#include <dirent.h>
#include <unistd.h>
#include <time.h>

int cli_quiet = 0;

double cli_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

int cli_corr_option(int argc, char **argv, int *a, cli_corr_common *c)
{
    const char *s = argv[*a];
    int more = *a + 1 < argc;
    if (!strcmp(s, "--quiet")) return 1;
    if (!strcmp(s, "--no-groom")) { c->groom = 0; return 1; }
    if (!more) return 0;
    if (!strcmp(s, "--out")) c->out = argv[++*a];
    else if (!strcmp(s, "--template")) c->tmpl = argv[++*a];
    else if (!strcmp(s, "--format")) c->fmt = argv[++*a];
    else if (!strcmp(s, "--jobs")) return cli_parse_size("--jobs", argv[++*a], &c->jobs, 1, 256) ? -1 : 1;
    else return 0;
    return 1;
}

int cli_corr_options_done(const cli_corr_common *c, int ninputs, char *ext, size_t en)
{
    if (!c->out || ninputs < 1) { fprintf(stderr, "ssm correspond: --out and at least one INPUT are required\n"); return -1; }
    return cli_format_ext("correspond", c->fmt ? c->fmt : "vtk", ext, en) ? -1 : 0;
}

void cli_progress(const char *fmt, ...)
{
    va_list ap;
    if (cli_quiet) return;
    va_start(ap, fmt);
    vfprintf(stderr, fmt, ap);
    va_end(ap);
}

void cli_basename_noext(char *out, size_t n, const char *path)
{
    const char *b = strrchr(path, '/'), *dot;
    size_t len;
    b = b ? b + 1 : path;
    dot = strchr(b, '.');
    len = dot && dot != b ? (size_t)(dot - b) : strlen(b);
    if (n == 0) return;
    if (len >= n) len = n - 1;
    memcpy(out, b, len);
    out[len] = 0;
}

int cli_join(char *out, size_t n, const char *dir, const char *name, const char *ext)
{
    int k = snprintf(out, n, "%s%s%s%s", dir, (*dir && dir[strlen(dir) - 1] != '/') ? "/" : "", name, ext);
    return (k < 0 || (size_t)k >= n) ? -1 : 0;
}

int cli_mkdirs(const char *dir)
{
    char buf[4096];
    size_t i, n = strlen(dir);
    struct stat st;
    if (n == 0 || n >= sizeof buf) return -1;
    memcpy(buf, dir, n + 1);
    for (i = 1; i <= n; i++) {
        if (buf[i] == '/' || buf[i] == 0) {
            char c = buf[i];
            buf[i] = 0;
            if (mkdir(buf, 0777) != 0 && errno != EEXIST) return -1;
            buf[i] = c;
        }
    }
    return (stat(dir, &st) == 0 && S_ISDIR(st.st_mode)) ? 0 : -1;
}

FILE *cli_atomic_open(const char *path, char *tmp, size_t n, char *err, size_t errn)
{
    FILE *f;
    int w = snprintf(tmp, n, "%s.tmp.%ld", path, (long)getpid());
    if (w < 0 || (size_t)w >= n) { snprintf(err, errn, "path too long"); return NULL; }
    f = fopen(tmp, "wb");
    if (!f) snprintf(err, errn, "cannot create %s: %s", tmp, strerror(errno));
    return f;
}

int cli_atomic_commit(FILE *f, const char *tmp, const char *path, char *err, size_t errn)
{
    if (ferror(f) || fflush(f) != 0) {
        snprintf(err, errn, "cannot write %s: %s", tmp, strerror(errno));
        fclose(f); remove(tmp); return -1;
    }
    if (fclose(f) != 0) { snprintf(err, errn, "cannot write %s: %s", tmp, strerror(errno)); remove(tmp); return -1; }
    if (rename(tmp, path) != 0) {
        snprintf(err, errn, "cannot rename %s to %s: %s", tmp, path, strerror(errno));
        remove(tmp); return -1;
    }
    return 0;
}

void cli_atomic_abort(FILE *f, const char *tmp)
{
    if (f) fclose(f);
    remove(tmp);
}

int cli_write_atomic(const char *path, const void *data, size_t size, char *err, size_t errn)
{
    char tmp[4200];
    FILE *f = cli_atomic_open(path, tmp, sizeof tmp, err, errn);
    if (!f) return -1;
    if (fwrite(data, 1, size, f) != size) {
        snprintf(err, errn, "cannot write %s: %s", tmp, strerror(errno));
        cli_atomic_abort(f, tmp); return -1;
    }
    return cli_atomic_commit(f, tmp, path, err, errn);
}

int cli_parse_size(const char *opt, const char *s, size_t *out, size_t lo, size_t hi)
{
    char *e; unsigned long long v;
    errno = 0;
    if (!s || !*s || *s == '-') goto bad;
    v = strtoull(s, &e, 10);
    if (errno || *e || v < lo || v > hi) goto bad;
    *out = (size_t)v;
    return 0;
bad:
    fprintf(stderr, "ssm: %s expects an integer in [%lu, %lu], got '%s'\n", opt, (unsigned long)lo,
            (unsigned long)hi, s ? s : "");
    return -1;
}

int cli_parse_u64(const char *opt, const char *s, uint64_t *out)
{
    char *e; unsigned long long v;
    errno = 0;
    if (!s || !*s || *s == '-') goto bad;
    v = strtoull(s, &e, 0);
    if (errno || *e) goto bad;
    *out = (uint64_t)v;
    return 0;
bad:
    fprintf(stderr, "ssm: %s expects a non-negative integer, got '%s'\n", opt, s ? s : "");
    return -1;
}

int cli_parse_double(const char *opt, const char *s, double *out)
{
    char *e; double v;
    errno = 0;
    if (!s || !*s) goto bad;
    v = strtod(s, &e);
    if (errno || *e || !isfinite(v)) goto bad;
    *out = v;
    return 0;
bad:
    fprintf(stderr, "ssm: %s expects a finite number, got '%s'\n", opt, s ? s : "");
    return -1;
}

/* The K x 3N matrix of cli_load_shapes (freed with free): on Linux in 2 MiB pages where the
   kernel gives them on request (transparent huge pages "madvise"), which turns the 48,000 page
   faults of first touching 200 x 40962 shapes, and the TLB misses of every pass over them, into
   about a hundred (0.3 s of system time on the 2-core VM, docs/ssm_pca.md). */
static double *shapes_alloc(size_t bytes)
{
#if defined(__linux__) && defined(MADV_HUGEPAGE)
    const size_t huge = (size_t)2 << 20;
    if (bytes >= 4 * huge) {
        void *p = NULL;
        size_t round = (bytes + huge - 1) / huge * huge;
        if (posix_memalign(&p, huge, round) != 0) return NULL;
        (void)madvise(p, round, MADV_HUGEPAGE);   /* advice only: without it the pages are 4 KiB */
        return (double *)p;
    }
#endif
    return (double *)malloc(bytes);
}

int cli_load_shapes(const char *cmd, int nfiles, char **files, double **X, size_t *N,
                    uint32_t **tris, size_t *nt)
{
    double *M = NULL;
    size_t n = 0;
    int f;
    sio_reader rd;   /* one file buffer for files 1.., each parsed straight into its row of M */
    *X = NULL; *N = 0;
    if (tris) { *tris = NULL; *nt = 0; }
    memset(&rd, 0, sizeof rd);
    for (f = 0; f < nfiles; f++) {
        sio_mesh m;
        sio_error e;
        sio_result r;
        size_t nv = 0;
        memset(&e, 0, sizeof e);
        if (f == 0) {   /* the whole mesh: its point count sizes M, its triangles are handed back */
            memset(&m, 0, sizeof m);
            r = sio_read_mesh_file(&m, files[f], &e);
            nv = m.nv;
        } else {        /* the reader refuses non-finite coordinates, as sio_read_mesh_file does */
            r = sio_read_points_file(&rd, files[f], M + (size_t)f * 3 * n, n, &nv, &e);
            if (r == SIO_ERR_CAPACITY) r = SIO_OK;   /* more points than the first: reported below */
        }
        if (r != SIO_OK) {
            fprintf(stderr, "ssm %s: %s: %s\n", cmd, files[f], e.msg[0] ? e.msg : sio_result_string(r));
            goto fail;
        }
        if (nv == 0) {
            fprintf(stderr, "ssm %s: %s: no points\n", cmd, files[f]);
            if (f == 0) sio_mesh_free(&m);
            goto fail;
        }
        if (f == 0) {
            n = m.nv;
            if (n > ((size_t)-1) / sizeof(double) / 3 / (size_t)nfiles) {
                fprintf(stderr, "ssm %s: %s: too many points\n", cmd, files[f]);
                sio_mesh_free(&m); return -1;
            }
            M = shapes_alloc(sizeof(double) * 3 * n * (size_t)nfiles);
            if (!M) { fprintf(stderr, "ssm %s: out of memory\n", cmd); sio_mesh_free(&m); return -1; }
            if (tris && m.nt) {
                *tris = (uint32_t *)malloc(sizeof(uint32_t) * 3 * m.nt);
                if (!*tris) { fprintf(stderr, "ssm %s: out of memory\n", cmd); sio_mesh_free(&m); free(M); return -1; }
                memcpy(*tris, m.t, sizeof(uint32_t) * 3 * m.nt);
                *nt = m.nt;
            }
            memcpy(M, m.v, sizeof(double) * 3 * n);
            sio_mesh_free(&m);
        } else if (nv != n) {
            fprintf(stderr, "ssm %s: %s: has %lu points but %s has %lu; shapes must be in correspondence\n",
                    cmd, files[f], (unsigned long)nv, files[0], (unsigned long)n);
            goto fail;
        }
    }
    sio_reader_free(&rd);
    *X = M; *N = n;
    return 0;
fail:
    sio_reader_free(&rd);
    free(M); if (tris) { free(*tris); *tris = NULL; *nt = 0; }
    return -1;
}

void cli_json_string(FILE *f, const char *s)
{
    fputc('"', f);
    for (; *s; s++) {
        unsigned char c = (unsigned char)*s;
        if (c == '"' || c == '\\') fprintf(f, "\\%c", c);
        else if (c < 0x20) fprintf(f, "\\u%04x", c);
        else fputc(c, f);
    }
    fputc('"', f);
}

void cli_json_array(FILE *f, const char *key, const double *v, size_t n, int last)
{
    size_t i;
    fprintf(f, "  \"%s\": [", key);
    for (i = 0; i < n; i++) {
        if (isfinite(v[i])) fprintf(f, "%s%.10g", i ? ", " : "", v[i]);
        else fprintf(f, "%snull", i ? ", " : "");
    }
    fprintf(f, "]%s\n", last ? "" : ",");
}

void cli_json_size_array(FILE *f, const char *key, const size_t *v, size_t n, int last)
{
    size_t i;
    fprintf(f, "  \"%s\": [", key);
    for (i = 0; i < n; i++) fprintf(f, "%s%lu", i ? ", " : "", (unsigned long)v[i]);
    fprintf(f, "]%s\n", last ? "" : ",");
}

void cli_frame_to_world(double *p, size_t n, const double origin[3], const double D[9])
{
    size_t i;
    for (i = 0; i < n; i++) {
        double x = p[3 * i], y = p[3 * i + 1], z = p[3 * i + 2];
        p[3 * i] = origin[0] + D[0] * x + D[1] * y + D[2] * z;
        p[3 * i + 1] = origin[1] + D[3] * x + D[4] * y + D[5] * z;
        p[3 * i + 2] = origin[2] + D[6] * x + D[7] * y + D[8] * z;
    }
}

static int cli__cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

double cli_median_sort(double *a, size_t n)
{
    qsort(a, n, sizeof(double), cli__cmp_double);
    return a[n / 2];
}

double cli_det3(const double D[9])
{
    return D[0] * (D[4] * D[8] - D[5] * D[7]) - D[1] * (D[3] * D[8] - D[5] * D[6]) + D[2] * (D[3] * D[7] - D[4] * D[6]);
}
void cli_mesh_to_world(double *p, size_t n, uint32_t *t, size_t nt, const double origin[3], const double D[9])
{
    size_t i;
    cli_frame_to_world(p, n, origin, D);
    if (cli_det3(D) < 0)
        for (i = 0; i < nt; i++) { uint32_t s = t[3 * i + 1]; t[3 * i + 1] = t[3 * i + 2]; t[3 * i + 2] = s; }
}

/* gmm_reg.h holds the method (gmmreg_grid_subsample); this keeps the tool's call shape. */
size_t cli_grid_subsample(const double *p, size_t n, size_t target, size_t *idx)
{
    size_t cnt = 0;
    if (n == 0) return 0;
    return gmmreg_grid_subsample(idx, &cnt, p, n, target, NULL) == GMMREG_OK ? cnt : 0;
}

double *cli_grid_subset_points(const double *pts, size_t n, size_t target, size_t *count)
{
    size_t *idx = n ? (size_t *)malloc(sizeof(size_t) * n) : NULL, m, i;
    double *out = NULL;
    *count = 0;
    if (!idx) return NULL;
    m = cli_grid_subsample(pts, n, target, idx);
    if (m) out = (double *)malloc(sizeof(double) * 3 * m);
    if (out) {
        for (i = 0; i < m; i++) memcpy(out + 3 * i, pts + 3 * idx[i], sizeof(double) * 3);
        *count = m;
    }
    free(idx);
    return out;
}

int cli_is_volume_path(const char *p)
{
    static const char *ext[] = {".nii", ".nii.gz", ".mha", ".mhd", ".nrrd", ".nhdr"};
    size_t n = strlen(p), i;
    for (i = 0; i < sizeof ext / sizeof ext[0]; i++) {
        size_t e = strlen(ext[i]);
        if (n > e && !strcmp(p + n - e, ext[i])) return 1;
    }
    return 0;
}

/* ---- Inputs are never modified (docs/cli.md) ---------------------------------------------- */

/* 1 when the directory d (its stat) is path itself (a directory) or one of its ancestors, after
   symlinks (realpath), compared by device and inode so bind mounts and ".." spellings match. */
static int cli__dir_holds(const struct stat *d, const char *path)
{
    char *rp = realpath(path, NULL), *s;
    struct stat st;
    int held = 0;
    if (!rp) return 0;
    if (stat(rp, &st) == 0 && S_ISDIR(st.st_mode) && st.st_dev == d->st_dev && st.st_ino == d->st_ino) held = 1;
    while (!held && (s = strrchr(rp, '/')) != NULL) {
        if (s == rp) s[1] = 0; else *s = 0;
        if (stat(rp, &st) == 0 && st.st_dev == d->st_dev && st.st_ino == d->st_ino) held = 1;
        if (s == rp) break;
    }
    free(rp);
    return held;
}

int cli_check_io(const char *cmd, char *const *in, size_t nin, char *const *out_files, size_t nof,
                 char *const *out_dirs, size_t nod)
{
    size_t i, j;
    struct stat so, si;
    for (j = 0; j < nof; j++) {
        if (!out_files[j] || stat(out_files[j], &so) != 0) continue;   /* not there yet: nothing to overwrite */
        for (i = 0; i < nin; i++)
            if (in[i] && stat(in[i], &si) == 0 && si.st_dev == so.st_dev && si.st_ino == so.st_ino) {
                fprintf(stderr, "ssm %s: --out %s is the input %s; refusing to overwrite an input (nothing written)\n", cmd,
                        out_files[j], in[i]);
                return -1;
            }
    }
    for (j = 0; j < nod; j++) {
        if (!out_dirs[j] || stat(out_dirs[j], &so) != 0 || !S_ISDIR(so.st_mode)) continue;
        for (i = 0; i < nin; i++)
            if (in[i] && cli__dir_holds(&so, in[i])) {
                fprintf(stderr, "ssm %s: --out %s holds the input %s; choose an output directory apart from the inputs "
                                "(nothing written)\n", cmd, out_dirs[j], in[i]);
                return -1;
            }
    }
    return 0;
}

int cli_check_argv(const char *cmd, int argc, char **argv)
{
    char **in = (char **)calloc((size_t)argc + 1, sizeof(char *)), **of = (char **)calloc((size_t)argc + 1, sizeof(char *));
    char **od = (char **)calloc((size_t)argc + 1, sizeof(char *));
    size_t nin = 0, nof = 0, nod = 0;
    int a, r;
    if (!in || !of || !od) { free(in); free(of); free(od); fprintf(stderr, "ssm %s: out of memory\n", cmd); return -1; }
    for (a = 0; a < argc; a++) {
        struct stat st;
        if (!strcmp(argv[a], "--out") && a + 1 < argc) {
            a++;
            if (stat(argv[a], &st) == 0 && S_ISDIR(st.st_mode)) od[nod++] = argv[a]; else of[nof++] = argv[a];
        } else if (stat(argv[a], &st) == 0) in[nin++] = argv[a];
    }
    r = cli_check_io(cmd, in, nin, of, nof, od, nod);
    free(in); free(of); free(od);
    return r;
}

int cli_check_repeats(const char *cmd, int argc, char **argv, const char *const *repeatable)
{
    int a, b;
    for (a = 0; a < argc; a++) {
        const char *const *r;
        int rep = 0;
        if (strncmp(argv[a], "--", 2) || !argv[a][2] || strchr(argv[a], ' ') || strchr(argv[a], '=')) continue;
        for (r = repeatable; r && *r; r++) if (!strcmp(*r, argv[a])) rep = 1;
        if (rep) continue;
        for (b = a + 1; b < argc; b++)
            if (!strcmp(argv[a], argv[b])) {
                fprintf(stderr, "ssm %s: %s given twice; give it once\n", cmd, argv[a]);
                return -1;
            }
    }
    return 0;
}

/* ---- Per-subject outputs of a run: stale ones marked, a manifest in qc.json ----------------- */

char *cli_read_text_file(const char *path, size_t *n)
{
    FILE *f = fopen(path, "rb");
    char *b = NULL;
    long len;
    *n = 0;
    if (!f) return NULL;
    if (fseek(f, 0, SEEK_END) == 0 && (len = ftell(f)) >= 0 && fseek(f, 0, SEEK_SET) == 0 &&
        (b = (char *)malloc((size_t)len + 1)) != NULL) {
        if (fread(b, 1, (size_t)len, f) != (size_t)len) { free(b); b = NULL; }
        else { b[len] = 0; *n = (size_t)len; }
    }
    fclose(f);
    return b;
}

/* The next JSON string after p (p at or before its opening quote) into out; returns the position
   after its closing quote, NULL at the end or when it does not fit. Escapes kept simple: \" \\ \/. */
static const char *cli__json_str(const char *p, char *out, size_t n)
{
    size_t k = 0;
    while (*p == ' ' || *p == '\n' || *p == '\t' || *p == '\r') p++;
    if (*p != '"') return NULL;
    for (p++; *p && *p != '"'; p++) {
        char c = *p;
        if (c == '\\' && p[1]) c = *++p;
        if (k + 1 >= n) return NULL;
        out[k++] = c;
    }
    if (*p != '"') return NULL;
    out[k] = 0;
    return p + 1;
}

/* A file name of DIR that a qc.json may list: no directory part, not "." or "..". */
static int cli__plain_name(const char *s)
{
    return *s && !strchr(s, '/') && strcmp(s, ".") && strcmp(s, "..");
}

int cli_manifest_list(const char *dir, char ***names, size_t *n, int any_output)
{
    char path[4200], name[1024], *txt, **v = NULL;
    const char *p;
    size_t len, cap = 0;
    *names = NULL; *n = 0;
    if (cli_join(path, sizeof path, dir, "qc", ".json")) return -1;
    if (!(txt = cli_read_text_file(path, &len))) {   /* ssm augment's directory: its augment.json carries the list */
        if (cli_join(path, sizeof path, dir, "augment", ".json") || !(txt = cli_read_text_file(path, &len))) return -1;
        any_output = 0;
    }
    if ((p = strstr(txt, "\n  \"files\": [")) != NULL) {
        p = strchr(p, '[') + 1;
        for (;;) {
            const char *q = cli__json_str(p, name, sizeof name);
            if (!q) break;
            if (cli__plain_name(name)) {
                if (*n == cap) { char **w = (char **)realloc(v, (cap = cap ? 2 * cap : 16) * sizeof *v); if (!w) break; v = w; }
                if ((v[*n] = strdup(name)) != NULL) (*n)++;
            }
            p = q;
            while (*p == ' ' || *p == '\n') p++;
            if (*p != ',') break;
            p++;
        }
    } else if (any_output) {   /* a qc.json of before the manifest: every subject's "output" */
        for (p = txt; (p = strstr(p, "\"output\": ")) != NULL;) {
            const char *q = cli__json_str(p + 10, name, sizeof name);
            p += 10;
            if (!q || !cli__plain_name(name)) continue;
            if (*n == cap) { char **w = (char **)realloc(v, (cap = cap ? 2 * cap : 16) * sizeof *v); if (!w) break; v = w; }
            if ((v[*n] = strdup(name)) != NULL) (*n)++;
        }
    } else { free(txt); return -1; }
    free(txt);
    *names = v;
    return 0;
}

void cli_names_free(char **names, size_t n)
{
    size_t i;
    for (i = 0; names && i < n; i++) free(names[i]);
    free(names);
}

/* DIR/file renamed DIR/file.stale and recorded in rf; a file that is not there but has a .stale
   copy (an even earlier run's) is recorded too, not renamed, so that cli_outputs_end drops that
   copy when this run writes the file again. */
static void cli__mark_stale(const char *cmd, const char *dir, const char *file, cli_run_files *rf)
{
    char p[4200], s[4300], **w;
    unsigned char *r;
    struct stat st;
    int renamed = 1;
    if (cli_join(p, sizeof p, dir, file, "")) return;
    snprintf(s, sizeof s, "%s.stale", p);
    if (stat(p, &st) != 0) {
        if (stat(s, &st) != 0 || !S_ISREG(st.st_mode)) return;
        renamed = 0;
    } else if (!S_ISREG(st.st_mode)) return;
    else if (rename(p, s) != 0) { fprintf(stderr, "ssm %s: %s: cannot mark as stale: %s\n", cmd, p, strerror(errno)); return; }
    w = (char **)realloc(rf->moved, (rf->n + 1) * sizeof *w);
    if (!w) return;
    rf->moved = w;
    r = (unsigned char *)realloc(rf->renamed, rf->n + 1);
    if (!r) return;
    rf->renamed = r;
    if (!(w[rf->n] = strdup(p))) return;
    r[rf->n] = (unsigned char)renamed;
    rf->n++;
}

void cli_outputs_begin_ext(const char *cmd, int argc, char **argv, const char *const *exts, cli_run_files *rf)
{
    char name[512], file[600], **old = NULL;
    size_t i, nold = 0;
    int a;
    const char *const *x;
    memset(rf, 0, sizeof *rf);
    for (a = 0; a + 1 < argc; a++) if (!strcmp(argv[a], "--out")) rf->dir = argv[++a];
    for (a = 0; a < argc; a++) if (!strcmp(argv[a], "--help") || !strcmp(argv[a], "-h")) rf->dir = NULL;
    if (!rf->dir) return;
    if (cli_manifest_list(rf->dir, &old, &nold, 1) == 0)
        for (i = 0; i < nold; i++) cli__mark_stale(cmd, rf->dir, old[i], rf);
    cli_names_free(old, nold);
    for (a = 0; a < argc; a++) {
        struct stat st;
        if (!strcmp(argv[a], "--out") || !strcmp(argv[a], "--format")) { a++; continue; }
        if (stat(argv[a], &st) != 0 || !S_ISREG(st.st_mode)) continue;   /* an input file (or the template) */
        cli_basename_noext(name, sizeof name, argv[a]);
        for (x = exts; x && *x; x++) {
            snprintf(file, sizeof file, "%s.%s", name, *x);
            cli__mark_stale(cmd, rf->dir, file, rf);
        }
    }
    cli__mark_stale(cmd, rf->dir, "qc.json", rf);   /* a run that stops early leaves no qc.json naming stale files */
}

void cli_outputs_begin(const char *cmd, int argc, char **argv, cli_run_files *rf)
{
    const char *ext[2] = {"vtk", NULL};
    int a;
    for (a = 0; a + 1 < argc; a++) if (!strcmp(argv[a], "--format")) ext[0] = argv[++a];
    cli_outputs_begin_ext(cmd, argc, argv, ext, rf);
}

void cli_outputs_begin_prefix(const char *cmd, const char *dir, const char *prefix, const char *manifest, cli_run_files *rf)
{
    DIR *d = opendir(dir);
    struct dirent *e;
    size_t lp = strlen(prefix);
    char p2[4200];
    memset(rf, 0, sizeof *rf);
    rf->dir = dir;
    if (!d) return;
    while ((e = readdir(d)) != NULL) {
        size_t l = strlen(e->d_name);
        if (l <= lp || strncmp(e->d_name, prefix, lp)) continue;
        if (strstr(e->d_name, ".tmp")) continue;   /* a writer's temporary */
        if (l > 6 && !strcmp(e->d_name + l - 6, ".stale")) {   /* an earlier copy: dropped if written again */
            char base[1024];
            struct stat st;
            if (l - 6 >= sizeof base) continue;
            memcpy(base, e->d_name, l - 6);
            base[l - 6] = 0;
            if (!cli_join(p2, sizeof p2, dir, base, "") && stat(p2, &st) == 0) continue;   /* renamed below when the scan meets it */
            cli__mark_stale(cmd, dir, base, rf);
            continue;
        }
        cli__mark_stale(cmd, dir, e->d_name, rf);
    }
    closedir(d);
    if (manifest) cli__mark_stale(cmd, dir, manifest, rf);
}

int cli_write_manifest_list(FILE *f, const char *dir, char *const *names, size_t n)
{
    char p[4200];
    size_t i, k = 0;
    struct stat st;
    fprintf(f, "\"files\": [");
    for (i = 0; i < n; i++) {
        if (!names[i] || cli_join(p, sizeof p, dir, names[i], "") || stat(p, &st) != 0) continue;   /* listed only when written */
        fprintf(f, "%s", k++ ? ", " : "");
        cli_json_string(f, names[i]);
    }
    fprintf(f, "]");
    return (int)k;
}

void cli_outputs_restore(cli_run_files *rf)
{
    char s[4300];
    size_t i;
    for (i = 0; i < rf->n; i++) {
        struct stat st;
        snprintf(s, sizeof s, "%s.stale", rf->moved[i]);
        if (rf->renamed[i] && stat(rf->moved[i], &st) != 0) rename(s, rf->moved[i]);
    }
    cli_names_free(rf->moved, rf->n);
    free(rf->renamed);
    memset(rf, 0, sizeof *rf);
}

int cli_outputs_end(const char *cmd, cli_run_files *rf)
{
    char path[4200], f[4300], s[4400], err[256], **out = NULL;
    char *txt, *end, *buf;
    const char *dir = rf->dir;
    size_t len, i, n = 0, k, cap;
    struct stat st;
    size_t kept = 0;
    for (i = 0; i < rf->n; i++) {   /* what this run did not write again stays marked; say so */
        snprintf(s, sizeof s, "%s.stale", rf->moved[i]);
        if (stat(rf->moved[i], &st) == 0) remove(s);
        else if (rf->renamed[i] && stat(s, &st) == 0) kept++;
    }
    if (kept) cli_progress("ssm %s: %lu output(s) of an earlier run not produced again are kept as <file>.stale in %s\n", cmd,
                           (unsigned long)kept, dir);
    cli_names_free(rf->moved, rf->n);
    free(rf->renamed);
    rf->moved = NULL; rf->renamed = NULL; rf->n = 0;
    if (!dir || cli_join(path, sizeof path, dir, "qc", ".json") || !(txt = cli_read_text_file(path, &len))) return 0;   /* no qc.json: nothing to list */
    if (strstr(txt, "\n  \"files\": [")) { free(txt); return 0; }   /* the method wrote its own */
    end = strrchr(txt, '}');
    if (!end || cli_manifest_list(dir, &out, &n, 1)) { free(txt); cli_names_free(out, n); return 0; }
    cap = (size_t)(end - txt) + 64;
    for (i = 0; i < n; i++) cap += strlen(out[i]) * 2 + 8;
    buf = (char *)malloc(cap);
    if (!buf) { free(txt); cli_names_free(out, n); fprintf(stderr, "ssm %s: out of memory\n", cmd); return -1; }
    k = (size_t)(end - txt);
    while (k > 0 && (txt[k - 1] == '\n' || txt[k - 1] == ' ')) k--;
    memcpy(buf, txt, k);
    k += (size_t)sprintf(buf + k, ",\n  \"files\": [");
    for (i = 0; i < n; i++) {
        /* listed only when written: a subject that failed has no output */
        if (cli_join(f, sizeof f, dir, out[i], "") || stat(f, &st) != 0) continue;
        k += (size_t)sprintf(buf + k, "%s\"", k && buf[k - 1] == '[' ? "" : ", ");
        {
            const char *c;
            for (c = out[i]; *c; c++) { if (*c == '"' || *c == '\\') buf[k++] = '\\'; buf[k++] = *c; }
        }
        buf[k++] = '"';
    }
    k += (size_t)sprintf(buf + k, "]\n}\n");
    free(txt);
    cli_names_free(out, n);
    if (cli_write_atomic(path, buf, k, err, sizeof err)) { fprintf(stderr, "ssm %s: %s: %s\n", cmd, path, err); free(buf); return -1; }
    free(buf);
    return 0;
}

int cli_expand_dirs(const char *cmd, int *nf, char ***files, char ***owned, size_t *nowned)
{
    char **in = *files, **out = NULL, **own = NULL, **names = NULL, path[4200];
    size_t n = 0, no = 0, cap = (size_t)*nf + 1, nn = 0, j;
    int f;
    *owned = NULL; *nowned = 0;
    out = (char **)malloc(cap * sizeof *out);
    own = (char **)malloc(cap * sizeof *own);
    if (!out || !own) goto nomem;
    for (f = 0; f < *nf; f++) {
        struct stat st;
        if (stat(in[f], &st) != 0 || !S_ISDIR(st.st_mode)) { out[n++] = in[f]; continue; }
        if (cli_manifest_list(in[f], &names, &nn, 0)) {
            char mp[4200];
            struct stat ms;
            if (!cli_join(mp, sizeof mp, in[f], "metrics", ".json") && stat(mp, &ms) == 0) {
                /* an ssm build directory: its models are in DIR/<method>/ */
                DIR *d = opendir(in[f]);
                struct dirent *de;
                fprintf(stderr, "ssm %s: %s: an ssm build directory; give one method's directory:", cmd, in[f]);
                while (d && (de = readdir(d)) != NULL) {
                    char q[4200];
                    if (de->d_name[0] == '.' || cli_join(mp, sizeof mp, in[f], de->d_name, "") || cli_join(q, sizeof q, mp, "qc", ".json")) continue;
                    if (stat(q, &ms) == 0) fprintf(stderr, " %s", mp);
                }
                if (d) closedir(d);
                fprintf(stderr, "\n");
            } else
                fprintf(stderr, "ssm %s: %s: a directory needs a qc.json (or augment.json) with a \"files\" list (written by ssm correspond, "
                                "groom, augment or build); none there\n", cmd, in[f]);
            goto fail;
        }
        for (j = 0; j < nn && cli_is_volume_path(names[j]); j++) {}
        if (j == nn) {
            fprintf(stderr, "ssm %s: %s: its manifest lists no mesh files (%s)\n", cmd, in[f],
                    nn ? "only volumes: ssm groom --genus0 writes meshes" : "every subject failed?");
            goto fail;
        }
        {
            size_t c2 = cap + nn;
            char **o2 = (char **)realloc(out, c2 * sizeof *out), **w2;
            if (!o2) goto nomem;
            out = o2;
            w2 = (char **)realloc(own, c2 * sizeof *own);
            if (!w2) goto nomem;
            own = w2; cap = c2;
        }
        for (j = 0; j < nn; j++) {
            if (cli_is_volume_path(names[j])) continue;   /* shapes are meshes: ssm groom's volumes stay out */
            if (cli_join(path, sizeof path, in[f], names[j], "")) { fprintf(stderr, "ssm %s: %s: path too long\n", cmd, in[f]); goto fail; }
            if (!(own[no] = strdup(path))) goto nomem;
            out[n++] = own[no++];
        }
        cli_names_free(names, nn); names = NULL; nn = 0;
    }
    out[n] = NULL;
    free(in);
    *files = out; *nf = (int)n; *owned = own; *nowned = no;
    return 0;
nomem:
    fprintf(stderr, "ssm %s: out of memory\n", cmd);
fail:
    cli_names_free(names, nn);
    cli_expand_free(own, no);
    free(out);
    return -1;
}

void cli_expand_free(char **owned, size_t nowned)
{
    cli_names_free(owned, nowned);
}

int cli_progress_tty(void)
{
    return !cli_quiet && isatty(2);
}

int cli_check_file(const char *cmd, const char *opt, const char *path)
{
    struct stat st;
    if (stat(path, &st) != 0) { fprintf(stderr, "ssm %s: %s %s: %s\n", cmd, opt, path, strerror(errno)); return -1; }
    if (S_ISDIR(st.st_mode)) { fprintf(stderr, "ssm %s: %s %s is a directory, not a file\n", cmd, opt, path); return -1; }
    if (!S_ISREG(st.st_mode)) { fprintf(stderr, "ssm %s: %s %s is not a regular file\n", cmd, opt, path); return -1; }
    return 0;
}

void cli_shapes_error(const char *cmd, int degenerate, const char *reason, size_t K)
{
    if (degenerate)   /* a property of the population, not of one file */
        fprintf(stderr, "ssm %s: the %lu shapes do not vary after alignment (identical shapes, or too few distinct ones): %s\n", cmd,
                (unsigned long)K, reason);
    else
        fprintf(stderr, "ssm %s: the %lu shapes: %s\n", cmd, (unsigned long)K, reason);
}

/* distinct non-zero values of a label volume, up to max of them into vals; returns their count
   (stops counting at max + 1); 0 for a volume with a non-integer value (a field) */
static size_t cli__labels(const float *d, size_t n, float *vals, size_t max)
{
    size_t i, k = 0, j;
    for (i = 0; i < n; i++) {
        if (d[i] == 0.0f) continue;
        if (d[i] != floorf(d[i])) return 0;   /* a field (ssm groom --antialias, --sdf), not a label map */
        for (j = 0; j < k && vals[j] != d[i]; j++) {}
        if (j < k) continue;
        if (k < max) vals[k] = d[i];
        if (++k > max) break;
    }
    return k;
}

int cli_check_labels(const float *data, size_t n, int label, int all, const char *hint, char *err, size_t en)
{
    float v[3];
    char list[96];
    size_t k, i, w = 0;
    if (label || all) return 0;
    k = cli__labels(data, n, v, 3);
    if (k < 2) return 0;
    for (i = 0; i < k && i < 3; i++) w += (size_t)snprintf(list + w, sizeof list - w, "%s%g", i ? ", " : "", (double)v[i]);
    if (k > 3) snprintf(list + w, sizeof list - w, ", ...");
    snprintf(err, en, "holds several labels (%s); %s", list,
             hint ? hint : "extract one structure first (ssm groom --label L), or merge them (ssm groom --labels all)");
    return -1;
}

void cli_mark_stale_prefix(const char *cmd, const char *dir, const char *prefix, const char *ext)
{
    DIR *d = opendir(dir);
    struct dirent *e;
    size_t lp = strlen(prefix), le = strlen(ext);
    cli_run_files rf;
    memset(&rf, 0, sizeof rf);
    if (!d) return;
    while ((e = readdir(d)) != NULL) {
        size_t l = strlen(e->d_name);
        if (l > lp + le && !strncmp(e->d_name, prefix, lp) && !strcmp(e->d_name + l - le, ext)) cli__mark_stale(cmd, dir, e->d_name, &rf);
    }
    closedir(d);
    {
        size_t i, nr = 0;
        for (i = 0; i < rf.n; i++) nr += rf.renamed[i];
        if (nr) cli_progress("ssm %s: %lu file(s) %s*%s of an earlier run in %s renamed <file>.stale\n", cmd, (unsigned long)nr, prefix, ext, dir);
    }
    cli_names_free(rf.moved, rf.n);
    free(rf.renamed);
}

int cli_format_ext(const char *cmd, const char *fmt, char *ext, size_t n)
{
    char probe[40];
    snprintf(ext, n, ".%s", fmt);
    snprintf(probe, sizeof probe, "x%s", ext);
    if (strlen(fmt) + 2 > n || strlen(fmt) + 2 > sizeof probe || sio_format_from_path(probe) == SIO_AUTO) { fprintf(stderr, "ssm %s: unknown --format %s\n", cmd, fmt); return -1; }
    return 0;
}

int cli_method_is(int argc, char **argv, const char *const *names)
{
    int a;
    size_t k;
    for (a = 0; a + 1 < argc; a++)
        if (!strcmp(argv[a], "--method")) {
            for (k = 0; names[k]; k++) if (!strcmp(argv[a + 1], names[k])) return 1;
            return 0;
        }
    return 0;
}

FILE *cli_qc_open(const char *cmd, const char *dir, char *qcpath, size_t qn, char *tmp, size_t tn)
{
    FILE *f;
    if (cli_join(qcpath, qn, dir, "qc", ".json") || (size_t)snprintf(tmp, tn, "%s.tmp", qcpath) >= tn) {
        fprintf(stderr, "ssm %s: %s: path too long\n", cmd, dir);
        return NULL;
    }
    f = fopen(tmp, "w");
    if (!f) fprintf(stderr, "ssm %s: %s: cannot write\n", cmd, tmp);
    return f;
}

int cli_qc_close(const char *cmd, FILE *f, const char *tmp, const char *qcpath, int failures, long flagged, size_t K)
{
    int bad = ferror(f) != 0;
    bad |= fclose(f) != 0;
    if (bad || rename(tmp, qcpath) != 0) {
        remove(tmp);
        fprintf(stderr, "ssm %s: %s: cannot write\n", cmd, qcpath);
        return -1;
    }
    if (failures) fprintf(stderr, "ssm %s: %d of %lu subjects failed (see %s)\n", cmd, failures, (unsigned long)K, qcpath);
    if (flagged > 0) fprintf(stderr, "ssm %s: %ld subjects flagged (see %s)\n", cmd, flagged, qcpath);
    return 0;
}
