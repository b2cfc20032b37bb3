/* Shared helpers of the ssm tool. */
#define _POSIX_C_SOURCE 200809L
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
#include <unistd.h>

int cli_quiet = 0;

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

int cli_write_atomic(const char *path, const void *data, size_t size, char *err, size_t errn)
{
    char tmp[4200];
    FILE *f;
    if (snprintf(tmp, sizeof tmp, "%s.tmp.%ld", path, (long)getpid()) >= (int)sizeof tmp) {
        snprintf(err, errn, "path too long");
        return -1;
    }
    f = fopen(tmp, "wb");
    if (!f) { snprintf(err, errn, "cannot create %s: %s", tmp, strerror(errno)); return -1; }
    if (fwrite(data, 1, size, f) != size || fflush(f) != 0) {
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

int cli_load_shapes(const char *cmd, int nfiles, char **files, double **X, size_t *N,
                    uint32_t **tris, size_t *nt)
{
    double *M = NULL;
    size_t n = 0, i, k;
    int f;
    *X = NULL; *N = 0;
    if (tris) { *tris = NULL; *nt = 0; }
    for (f = 0; f < nfiles; f++) {
        sio_mesh m;
        sio_error e;
        sio_result r;
        memset(&m, 0, sizeof m);
        memset(&e, 0, sizeof e);
        r = sio_read_mesh_file(&m, files[f], &e);
        if (r != SIO_OK) {
            fprintf(stderr, "ssm %s: %s: %s\n", cmd, files[f], e.msg[0] ? e.msg : sio_result_string(r));
            free(M); if (tris) { free(*tris); *tris = NULL; }
            return -1;
        }
        if (m.nv == 0) {
            fprintf(stderr, "ssm %s: %s: no points\n", cmd, files[f]);
            sio_mesh_free(&m); free(M); if (tris) { free(*tris); *tris = NULL; }
            return -1;
        }
        if (f == 0) {
            n = m.nv;
            if (n > ((size_t)-1) / sizeof(double) / 3 / (size_t)nfiles) {
                fprintf(stderr, "ssm %s: %s: too many points\n", cmd, files[f]);
                sio_mesh_free(&m); return -1;
            }
            M = (double *)malloc(sizeof(double) * 3 * n * (size_t)nfiles);
            if (!M) { fprintf(stderr, "ssm %s: out of memory\n", cmd); sio_mesh_free(&m); return -1; }
            if (tris && m.nt) {
                *tris = (uint32_t *)malloc(sizeof(uint32_t) * 3 * m.nt);
                if (!*tris) { fprintf(stderr, "ssm %s: out of memory\n", cmd); sio_mesh_free(&m); free(M); return -1; }
                memcpy(*tris, m.t, sizeof(uint32_t) * 3 * m.nt);
                *nt = m.nt;
            }
        } else if (m.nv != n) {
            fprintf(stderr, "ssm %s: %s: has %lu points but %s has %lu; shapes must be in correspondence\n",
                    cmd, files[f], (unsigned long)m.nv, files[0], (unsigned long)n);
            sio_mesh_free(&m); free(M); if (tris) { free(*tris); *tris = NULL; }
            return -1;
        }
        for (i = 0; i < 3 * n; i++) {
            if (!isfinite(m.v[i])) {
                k = i / 3;
                fprintf(stderr, "ssm %s: %s: point %lu is not finite\n", cmd, files[f], (unsigned long)k);
                sio_mesh_free(&m); free(M); if (tris) { free(*tris); *tris = NULL; }
                return -1;
            }
        }
        memcpy(M + (size_t)f * 3 * n, m.v, sizeof(double) * 3 * n);
        sio_mesh_free(&m);
    }
    *X = M; *N = n;
    return 0;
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
