/* The report's pictures: a small software rasteriser (orthographic camera, z-buffer, flat or
   Gouraud Lambert shading, viridis colour map) and a PNG writer (the deflate stream and CRC-32 of
   shape_io.h, zlib framing and Adler-32 here). A test includes this file after shape_io.h's
   implementation. */
#include "report.h"
#include "shape_io.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>

int rs_image_init(rs_image *im, int w, int h, const unsigned char bg[3])
{
    size_t i, n;
    memset(im, 0, sizeof *im);
    if (w <= 0 || h <= 0 || w > 8192 || h > 8192) return -1;
    n = (size_t)w * (size_t)h;
    im->rgb = (unsigned char *)malloc(3 * n);
    im->z = (double *)malloc(n * sizeof(double));
    if (!im->rgb || !im->z) { rs_image_free(im); return -1; }
    im->w = w; im->h = h;
    for (i = 0; i < n; i++) {
        im->rgb[3 * i] = bg[0]; im->rgb[3 * i + 1] = bg[1]; im->rgb[3 * i + 2] = bg[2];
        im->z[i] = -HUGE_VAL;
    }
    return 0;
}

void rs_image_free(rs_image *im)
{
    free(im->rgb); free(im->z);
    memset(im, 0, sizeof *im);
}

void rs_light_default(rs_light *l)
{
    double d[3] = {-0.35, 0.45, 1.0}, n = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    l->dir[0] = d[0] / n; l->dir[1] = d[1] / n; l->dir[2] = d[2] / n;
    l->ambient = 0.25; l->diffuse = 0.75;
}

static void rs__matmul(double *C, const double *A, const double *B)
{
    int i, j, k;
    for (i = 0; i < 3; i++)
        for (j = 0; j < 3; j++) {
            double s = 0;
            for (k = 0; k < 3; k++) s += A[3 * i + k] * B[3 * k + j];
            C[3 * i + j] = s;
        }
}

void rs_view_axes(double R[9], int view, const double *F)
{
    /* camera rows (right, up, towards the viewer) in the frame's coordinates */
    static const double V[3][9] = {
        {1, 0, 0, 0, 1, 0, 0, 0, 1},     /* front: the frame's x right, y up */
        {0, 0, -1, 0, 1, 0, 1, 0, 0},    /* side: from +x */
        {1, 0, 0, 0, 0, -1, 0, 1, 0},    /* top: from +y */
    };
    static const double I[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    if (view < 0 || view > 2) view = 0;
    rs__matmul(R, V[view], F ? F : I);
}

void rs_view_fit(rs_view *v, const double R[9], const double *pts, size_t n, int w, int h, double margin)
{
    double lo[3] = {HUGE_VAL, HUGE_VAL, HUGE_VAL}, hi[3] = {-HUGE_VAL, -HUGE_VAL, -HUGE_VAL}, c[3], sx, sy;
    size_t i;
    int a;
    memcpy(v->R, R, sizeof v->R);
    v->centre[0] = v->centre[1] = v->centre[2] = 0;
    v->scale = 1;
    if (!n) return;
    for (i = 0; i < n; i++)
        for (a = 0; a < 3; a++) {
            double x = R[3 * a] * pts[3 * i] + R[3 * a + 1] * pts[3 * i + 1] + R[3 * a + 2] * pts[3 * i + 2];
            if (x < lo[a]) lo[a] = x;
            if (x > hi[a]) hi[a] = x;
        }
    for (a = 0; a < 3; a++) c[a] = 0.5 * (lo[a] + hi[a]);
    /* centre back in world coordinates: R is orthonormal, so R^T c */
    for (a = 0; a < 3; a++) v->centre[a] = R[a] * c[0] + R[3 + a] * c[1] + R[6 + a] * c[2];
    sx = hi[0] > lo[0] ? (1 - 2 * margin) * w / (hi[0] - lo[0]) : 1;
    sy = hi[1] > lo[1] ? (1 - 2 * margin) * h / (hi[1] - lo[1]) : 1;
    v->scale = sx < sy ? sx : sy;
}

void rs_principal_frame(double F[9], const double *pts, size_t n)
{
    /* cyclic Jacobi on the 3 x 3 covariance */
    double c[3] = {0, 0, 0}, A[9] = {0}, V[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1}, w[3];
    size_t i;
    int p, q, k, sweep, order[3] = {0, 1, 2};
    for (i = 0; i < n; i++) for (k = 0; k < 3; k++) c[k] += pts[3 * i + k] / (double)n;
    for (i = 0; i < n; i++)
        for (p = 0; p < 3; p++)
            for (q = 0; q < 3; q++) A[3 * p + q] += (pts[3 * i + p] - c[p]) * (pts[3 * i + q] - c[q]);
    for (sweep = 0; sweep < 50; sweep++) {
        double off = fabs(A[1]) + fabs(A[2]) + fabs(A[5]);
        if (off < 1e-14 * (fabs(A[0]) + fabs(A[4]) + fabs(A[8]) + 1e-300)) break;
        for (p = 0; p < 2; p++)
            for (q = p + 1; q < 3; q++) {
                double apq = A[3 * p + q], th, t, cs, sn;
                if (fabs(apq) < 1e-300) continue;
                th = (A[3 * q + q] - A[3 * p + p]) / (2 * apq);
                t = (th >= 0 ? 1 : -1) / (fabs(th) + sqrt(th * th + 1));
                cs = 1 / sqrt(t * t + 1); sn = t * cs;
                for (k = 0; k < 3; k++) {   /* A = J^T A J, columns then rows */
                    double akp = A[3 * k + p], akq = A[3 * k + q];
                    A[3 * k + p] = cs * akp - sn * akq; A[3 * k + q] = sn * akp + cs * akq;
                }
                for (k = 0; k < 3; k++) {
                    double apk = A[3 * p + k], aqk = A[3 * q + k];
                    A[3 * p + k] = cs * apk - sn * aqk; A[3 * q + k] = sn * apk + cs * aqk;
                }
                for (k = 0; k < 3; k++) {
                    double vkp = V[3 * k + p], vkq = V[3 * k + q];
                    V[3 * k + p] = cs * vkp - sn * vkq; V[3 * k + q] = sn * vkp + cs * vkq;
                }
            }
    }
    for (k = 0; k < 3; k++) w[k] = A[4 * k];
    for (p = 0; p < 3; p++)
        for (q = p + 1; q < 3; q++)
            if (w[order[q]] > w[order[p]]) { k = order[p]; order[p] = order[q]; order[q] = k; }
    for (p = 0; p < 3; p++) for (k = 0; k < 3; k++) F[3 * p + k] = V[3 * k + order[p]];
    /* right-handed: third row = first x second */
    F[6] = F[1] * F[5] - F[2] * F[4]; F[7] = F[2] * F[3] - F[0] * F[5]; F[8] = F[0] * F[4] - F[1] * F[3];
}

void rs_viridis(double t, unsigned char rgb[3])
{
    /* matplotlib's viridis at t = 0, 0.1, ..., 1 (the published 11-step table) */
    static const unsigned char V[11][3] = {{68, 1, 84}, {72, 36, 117}, {65, 68, 135}, {53, 95, 141}, {42, 120, 142},
                                           {33, 145, 140}, {34, 168, 132}, {68, 191, 112}, {122, 209, 81},
                                           {189, 223, 38}, {253, 231, 37}};
    double s;
    int i, k;
    if (!(t > 0)) t = 0;
    if (t > 1) t = 1;
    s = t * 10; i = (int)s;
    if (i > 9) i = 9;
    s -= i;
    for (k = 0; k < 3; k++) rgb[k] = (unsigned char)floor(V[i][k] + s * (V[i + 1][k] - V[i][k]) + 0.5);
}

/* colour (0..1 per channel) of a vertex or face: scalar via viridis, else the flat colour */
static void rs__colour(double *c, const double *scalar, size_t i, double lo, double hi, const unsigned char rgb[3])
{
    unsigned char u[3];
    int k;
    if (scalar) {
        rs_viridis(hi > lo ? (scalar[i] - lo) / (hi - lo) : 0.5, u);
        for (k = 0; k < 3; k++) c[k] = u[k] / 255.0;
    } else {
        for (k = 0; k < 3; k++) c[k] = rgb[k] / 255.0;
    }
}

static double rs__shade(const rs_light *l, const double n[3])
{
    double d = fabs(n[0] * l->dir[0] + n[1] * l->dir[1] + n[2] * l->dir[2]);
    return l->ambient + l->diffuse * d;
}

static void rs__normalise(double *n)
{
    double s = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    if (s > 0) { n[0] /= s; n[1] /= s; n[2] /= s; }
}

/* One triangle of screen positions s (x, y in pixels, z camera depth, larger nearer) with
   per-corner colours col (already shaded); barycentric interpolation at pixel centres. */
static void rs__triangle(rs_image *im, double s[3][3], double col[3][3])
{
    double area = (s[1][0] - s[0][0]) * (s[2][1] - s[0][1]) - (s[2][0] - s[0][0]) * (s[1][1] - s[0][1]);
    double xmn = s[0][0], xmx = s[0][0], ymn = s[0][1], ymx = s[0][1];
    int x0, x1, y0, y1, x, y, k;
    for (k = 1; k < 3; k++) {
        if (s[k][0] < xmn) xmn = s[k][0];
        if (s[k][0] > xmx) xmx = s[k][0];
        if (s[k][1] < ymn) ymn = s[k][1];
        if (s[k][1] > ymx) ymx = s[k][1];
    }
    if (area == 0 || !(xmx >= 0) || !(ymx >= 0) || xmn > im->w || ymn > im->h) return;
    x0 = (int)floor(xmn - 0.5); x1 = (int)ceil(xmx - 0.5);
    y0 = (int)floor(ymn - 0.5); y1 = (int)ceil(ymx - 0.5);
    if (x0 < 0) x0 = 0;
    if (y0 < 0) y0 = 0;
    if (x1 > im->w - 1) x1 = im->w - 1;
    if (y1 > im->h - 1) y1 = im->h - 1;
    for (y = y0; y <= y1; y++)
        for (x = x0; x <= x1; x++) {
            double px = x + 0.5, py = y + 0.5, b[3], z;
            size_t o;
            b[0] = ((s[1][0] - px) * (s[2][1] - py) - (s[2][0] - px) * (s[1][1] - py)) / area;
            b[1] = ((s[2][0] - px) * (s[0][1] - py) - (s[0][0] - px) * (s[2][1] - py)) / area;
            b[2] = 1 - b[0] - b[1];
            if (b[0] < -1e-12 || b[1] < -1e-12 || b[2] < -1e-12) continue;
            z = b[0] * s[0][2] + b[1] * s[1][2] + b[2] * s[2][2];
            o = (size_t)y * (size_t)im->w + (size_t)x;
            if (z <= im->z[o]) continue;
            im->z[o] = z;
            for (k = 0; k < 3; k++) {
                double c = b[0] * col[0][k] + b[1] * col[1][k] + b[2] * col[2][k];
                c = c < 0 ? 0 : c > 1 ? 1 : c;
                im->rgb[3 * o + (size_t)k] = (unsigned char)floor(255 * c + 0.5);
            }
        }
}

int rs_draw_mesh(rs_image *im, const rs_view *v, const rs_light *l, const double *pts, size_t nv, const uint32_t *tris,
                 size_t nt, const double *scalar, double lo, double hi, const unsigned char rgb[3], int gouraud)
{
    static const unsigned char grey[3] = {200, 200, 200};
    double *cam = NULL, *vn = NULL;
    size_t i, f;
    int k;
    if (!rgb) rgb = grey;
    for (f = 0; f < 3 * nt; f++) if (tris[f] >= nv) return -1;
    cam = (double *)malloc(sizeof(double) * 3 * (nv ? nv : 1));
    if (gouraud) vn = (double *)calloc(3 * (nv ? nv : 1), sizeof(double));
    if (!cam || (gouraud && !vn)) { free(cam); free(vn); return -1; }
    for (i = 0; i < nv; i++) {
        double d[3];
        for (k = 0; k < 3; k++) d[k] = pts[3 * i + k] - v->centre[k];
        for (k = 0; k < 3; k++) cam[3 * i + k] = v->R[3 * k] * d[0] + v->R[3 * k + 1] * d[1] + v->R[3 * k + 2] * d[2];
    }
    if (gouraud) {   /* area-weighted vertex normals, in camera coordinates */
        for (f = 0; f < nt; f++) {
            const double *a = cam + 3 * tris[3 * f], *b = cam + 3 * tris[3 * f + 1], *c = cam + 3 * tris[3 * f + 2];
            double e1[3], e2[3], n[3];
            for (k = 0; k < 3; k++) { e1[k] = b[k] - a[k]; e2[k] = c[k] - a[k]; }
            n[0] = e1[1] * e2[2] - e1[2] * e2[1]; n[1] = e1[2] * e2[0] - e1[0] * e2[2]; n[2] = e1[0] * e2[1] - e1[1] * e2[0];
            for (k = 0; k < 3; k++) { vn[3 * tris[3 * f] + k] += n[k]; vn[3 * tris[3 * f + 1] + k] += n[k]; vn[3 * tris[3 * f + 2] + k] += n[k]; }
        }
        for (i = 0; i < nv; i++) rs__normalise(vn + 3 * i);
    }
    for (f = 0; f < nt; f++) {
        double s[3][3], col[3][3];
        int j;
        for (j = 0; j < 3; j++) {
            const double *c = cam + 3 * tris[3 * f + j];
            s[j][0] = 0.5 * im->w + v->scale * c[0];
            s[j][1] = 0.5 * im->h - v->scale * c[1];
            s[j][2] = c[2];
        }
        if (gouraud) {
            for (j = 0; j < 3; j++) {
                uint32_t vi = tris[3 * f + j];
                double sh = rs__shade(l, vn + 3 * vi);
                rs__colour(col[j], scalar, vi, lo, hi, rgb);
                for (k = 0; k < 3; k++) col[j][k] *= sh;
            }
        } else {
            const double *a = cam + 3 * tris[3 * f], *b = cam + 3 * tris[3 * f + 1], *c = cam + 3 * tris[3 * f + 2];
            double e1[3], e2[3], n[3], sh, fc[3], ms = 0;
            for (k = 0; k < 3; k++) { e1[k] = b[k] - a[k]; e2[k] = c[k] - a[k]; }
            n[0] = e1[1] * e2[2] - e1[2] * e2[1]; n[1] = e1[2] * e2[0] - e1[0] * e2[2]; n[2] = e1[0] * e2[1] - e1[1] * e2[0];
            rs__normalise(n);
            sh = rs__shade(l, n);
            if (scalar) {
                for (j = 0; j < 3; j++) ms += scalar[tris[3 * f + j]] / 3;
                rs__colour(fc, &ms, 0, lo, hi, rgb);
            } else {
                rs__colour(fc, NULL, 0, lo, hi, rgb);
            }
            for (j = 0; j < 3; j++) for (k = 0; k < 3; k++) col[j][k] = fc[k] * sh;
        }
        rs__triangle(im, s, col);
    }
    free(cam); free(vn);
    return 0;
}

/* ---------------------------------------------------------------- PNG */
uint32_t rs_adler32(uint32_t a, const unsigned char *p, size_t n)
{
    uint32_t s1 = a & 0xffff, s2 = a >> 16;
    size_t i;
    for (i = 0; i < n; i++) {
        s1 += p[i]; if (s1 >= 65521) s1 -= 65521;
        s2 += s1; if (s2 >= 65521) s2 -= 65521;
    }
    return (s2 << 16) | s1;
}

typedef struct rs__bits { unsigned char *p; size_t n, cap; int fail; } rs__bits;

static void rs__byte(rs__bits *b, unsigned char c)
{
    if (b->n == b->cap) {
        size_t nc = b->cap ? 2 * b->cap : 4096;
        unsigned char *q = (unsigned char *)realloc(b->p, nc);
        if (!q) { b->fail = 1; return; }
        b->p = q; b->cap = nc;
    }
    b->p[b->n++] = c;
}

/* zlib stream of data (RFC 1950): the deflate stream is shape_io.h's own (sio_gzip_mem writes a
   10-byte gzip header without optional fields, the deflate data, then CRC-32 and size), wrapped
   in the zlib header and Adler-32 instead */
static int rs__zlib(rs__bits *b, const unsigned char *d, size_t n)
{
    void *gz = NULL;
    size_t gn = 0, i;
    sio_error e;
    uint32_t ad = rs_adler32(1, d, n);
    int k;
    memset(&e, 0, sizeof e);
    if (sio_gzip_mem(&gz, &gn, d, n, &e) != SIO_OK || gn < 18) { free(gz); return -1; }
    rs__byte(b, 0x78); rs__byte(b, 0x01);   /* deflate, 32K window, no dictionary; 0x7801 % 31 == 0 */
    for (i = 10; i < gn - 8; i++) rs__byte(b, ((const unsigned char *)gz)[i]);
    for (k = 3; k >= 0; k--) rs__byte(b, (unsigned char)(ad >> (8 * k)));
    free(gz);
    return b->fail ? -1 : 0;
}

static void rs__be32(unsigned char *p, uint32_t v)
{
    p[0] = (unsigned char)(v >> 24); p[1] = (unsigned char)(v >> 16); p[2] = (unsigned char)(v >> 8); p[3] = (unsigned char)v;
}

static void rs__chunk(rs__bits *o, const char *type, const unsigned char *data, size_t n)
{
    unsigned char len[4], crc[4];
    uint32_t c;
    size_t i;
    rs__be32(len, (uint32_t)n);
    for (i = 0; i < 4; i++) rs__byte(o, len[i]);
    for (i = 0; i < 4; i++) rs__byte(o, (unsigned char)type[i]);
    for (i = 0; i < n; i++) rs__byte(o, data[i]);
    c = sio_crc32(0, type, 4);
    c = sio_crc32(c, data, n);
    rs__be32(crc, c);
    for (i = 0; i < 4; i++) rs__byte(o, crc[i]);
}

int rs_png_encode(unsigned char **out, size_t *n, const unsigned char *rgb, int w, int h)
{
    static const unsigned char sig[8] = {137, 80, 78, 71, 13, 10, 26, 10};
    size_t row = 3 * (size_t)w, raw_n, y, x;
    unsigned char *raw, ihdr[13];
    rs__bits z, o;
    *out = NULL; *n = 0;
    if (w <= 0 || h <= 0 || w > 8192 || h > 8192) return -1;
    raw_n = (row + 1) * (size_t)h;
    raw = (unsigned char *)malloc(raw_n);
    if (!raw) return -1;
    for (y = 0; y < (size_t)h; y++) {   /* filter Up: background rows become zeros */
        unsigned char *r = raw + y * (row + 1);
        const unsigned char *cur = rgb + y * row, *up = y ? rgb + (y - 1) * row : NULL;
        r[0] = 2;
        for (x = 0; x < row; x++) r[1 + x] = (unsigned char)(cur[x] - (up ? up[x] : 0));
    }
    memset(&z, 0, sizeof z); memset(&o, 0, sizeof o);
    if (rs__zlib(&z, raw, raw_n)) { free(raw); free(z.p); return -1; }
    free(raw);
    for (x = 0; x < 8; x++) rs__byte(&o, sig[x]);
    rs__be32(ihdr, (uint32_t)w); rs__be32(ihdr + 4, (uint32_t)h);
    ihdr[8] = 8; ihdr[9] = 2; ihdr[10] = 0; ihdr[11] = 0; ihdr[12] = 0;   /* 8-bit RGB, no interlace */
    rs__chunk(&o, "IHDR", ihdr, 13);
    rs__chunk(&o, "IDAT", z.p, z.n);
    rs__chunk(&o, "IEND", NULL, 0);
    free(z.p);
    if (o.fail) { free(o.p); return -1; }
    *out = o.p; *n = o.n;
    return 0;
}

char *rs_base64(const unsigned char *p, size_t n)
{
    static const char T[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    char *s = (char *)malloc(4 * ((n + 2) / 3) + 1), *q = s;
    size_t i;
    if (!s) return NULL;
    for (i = 0; i + 2 < n; i += 3) {
        uint32_t v = ((uint32_t)p[i] << 16) | ((uint32_t)p[i + 1] << 8) | p[i + 2];
        *q++ = T[v >> 18]; *q++ = T[(v >> 12) & 63]; *q++ = T[(v >> 6) & 63]; *q++ = T[v & 63];
    }
    if (i < n) {
        uint32_t v = (uint32_t)p[i] << 16 | (i + 1 < n ? (uint32_t)p[i + 1] << 8 : 0);
        *q++ = T[v >> 18]; *q++ = T[(v >> 12) & 63];
        *q++ = i + 1 < n ? T[(v >> 6) & 63] : '=';
        *q++ = '=';
    }
    *q = 0;
    return s;
}

char *rs_png_data_uri(const rs_image *im)
{
    static const char pre[] = "data:image/png;base64,";
    unsigned char *png;
    size_t n;
    char *b, *s;
    if (rs_png_encode(&png, &n, im->rgb, im->w, im->h)) return NULL;
    b = rs_base64(png, n);
    free(png);
    if (!b) return NULL;
    s = (char *)malloc(sizeof pre + strlen(b));
    if (s) { memcpy(s, pre, sizeof pre - 1); strcpy(s + sizeof pre - 1, b); }
    free(b);
    return s;
}
