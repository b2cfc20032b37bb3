/* ssm build and its report (issue 15): the software rasteriser against an analytic sphere, the
   PNG writer read back by an independent reader (shape_io.h's inflate and CRC-32), and, through
   the tool ($SSM, default build/ssm): resume skips finished subjects, a corrupt input does not
   stop the others, and report.html renders in headless Chromium without console errors and
   with a non-blank screenshot (skipped with a printed reason when chromium is absent). */
#define _POSIX_C_SOURCE 200809L
#include "test_util.h"
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>
#define SHAPE_IO_IMPLEMENTATION
#include "shape_io.h"
#define SYNTH_IMPLEMENTATION
#include "synth.h"
#include "ssm/raster.c"

static char g_dir[256];

static int setup(void **state)
{
    (void)state;
    snprintf(g_dir, sizeof g_dir, "%s", tu_tmp_path("report"));   /* /tmp/shapekit_<pid>/report */
    return mkdir(g_dir, 0777) == 0 ? 0 : -1;
}
static int teardown(void **state)
{
    char cmd[400];
    (void)state;
    if (getenv("SHAPEKIT_KEEP")) { print_message("kept %s\n", g_dir); return 0; }
    snprintf(cmd, sizeof cmd, "rm -rf %s", g_dir);
    return system(cmd) == -1;
}

/* Unit sphere: an octahedron subdivided `level` times, projected on the sphere (outward CCW). */
static void sphere_mesh(int level, double **v, size_t *nv, uint32_t **t, size_t *nt)
{
    static const double o[6][3] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
    static const uint32_t f[8][3] = {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4}, {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}};
    size_t n = 8, cap_t = 8u << (2 * level), cap_v = 3 * cap_t + 6, i, k, l;
    double *V = (double *)malloc(sizeof(double) * 3 * cap_v);
    uint32_t *T = (uint32_t *)malloc(sizeof(uint32_t) * 3 * cap_t), *T2 = (uint32_t *)malloc(sizeof(uint32_t) * 3 * cap_t);
    size_t m = 6;
    assert_non_null(V); assert_non_null(T); assert_non_null(T2);
    memcpy(V, o, sizeof o); memcpy(T, f, sizeof f);
    for (l = 0; l < (size_t)level; l++) {
        size_t n2 = 0;
        for (i = 0; i < n; i++) {
            uint32_t a = T[3 * i], b = T[3 * i + 1], c = T[3 * i + 2], mid[3];
            uint32_t e[3][2] = {{a, b}, {b, c}, {c, a}};
            for (k = 0; k < 3; k++) {   /* duplicate midpoints are fine for rendering */
                double s = 0; int d;
                for (d = 0; d < 3; d++) { V[3 * m + d] = 0.5 * (V[3 * e[k][0] + d] + V[3 * e[k][1] + d]); s += V[3 * m + d] * V[3 * m + d]; }
                for (d = 0; d < 3; d++) V[3 * m + d] /= sqrt(s);
                mid[k] = (uint32_t)m++;
            }
            { uint32_t q[4][3] = {{a, mid[0], mid[2]}, {mid[0], b, mid[1]}, {mid[2], mid[1], c}, {mid[0], mid[1], mid[2]}};
              memcpy(T2 + 3 * n2, q, sizeof q); n2 += 4; }
        }
        memcpy(T, T2, sizeof(uint32_t) * 3 * n2);
        n = n2;
    }
    free(T2);
    *v = V; *nv = m; *t = T; *nt = n;
}

/* Gouraud rendering of a fine sphere against the per-pixel shading of the ideal sphere. */
static void test_raster_sphere(void **state)
{
    const int W = 128, H = 112;
    const double R = 50;   /* pixels per unit: the sphere's radius on screen */
    static const unsigned char bg[3] = {255, 255, 255}, col[3] = {200, 180, 160};
    double *v, diff = 0, maxd = 0, I3[9];
    size_t nv, nt, n_in = 0, bad_cover = 0;
    uint32_t *t;
    rs_image im;
    rs_view view;
    rs_light light;
    int x, y, k;
    (void)state;
    sphere_mesh(5, &v, &nv, &t, &nt);
    assert_int_equal(rs_image_init(&im, W, H, bg), 0);
    rs_light_default(&light);
    rs_view_axes(I3, 0, NULL);
    memcpy(view.R, I3, sizeof I3);
    view.centre[0] = view.centre[1] = view.centre[2] = 0; view.scale = R;
    assert_int_equal(rs_draw_mesh(&im, &view, &light, v, nv, t, nt, NULL, 0, 1, col, 1), 0);
    for (y = 0; y < H; y++)
        for (x = 0; x < W; x++) {
            double px = (x + 0.5 - 0.5 * W) / R, py = (0.5 * H - (y + 0.5)) / R, r2 = px * px + py * py;
            const unsigned char *p = im.rgb + 3 * ((size_t)y * W + (size_t)x);
            int is_bg = p[0] == 255 && p[1] == 255 && p[2] == 255;
            if (r2 < (1 - 2 / R) * (1 - 2 / R)) {
                double n[3] = {px, py, sqrt(1 - r2)}, sh = light.ambient + light.diffuse * fabs(n[0] * light.dir[0] + n[1] * light.dir[1] + n[2] * light.dir[2]);
                for (k = 0; k < 3; k++) {
                    double want = 255 * (col[k] / 255.0) * sh, d = fabs(want - p[k]);
                    diff += d; if (d > maxd) maxd = d;
                }
                n_in++;
                if (is_bg) bad_cover++;
            } else if (r2 > (1 + 1 / R) * (1 + 1 / R) && !is_bg) {
                bad_cover++;
            }
        }
    diff /= 3.0 * (double)n_in;
    print_message("  sphere: %lu interior pixels, mean |diff| %.3f, max %.1f levels, coverage errors %lu\n",
                  (unsigned long)n_in, diff, maxd, (unsigned long)bad_cover);
    assert_true(n_in > 6000);
    assert_int_equal(bad_cover, 0);
    assert_true(diff < 1.5);   /* 8192 faces: interpolated shading within a level or so (measured 0.97) */
    assert_true(maxd < 8);     /* measured 4.7 */
    /* flat shading: the same picture within the facets' angular size (about 3 deg) */
    {
        rs_image fl;
        double fd = 0;
        size_t i, np = (size_t)W * H;
        assert_int_equal(rs_image_init(&fl, W, H, bg), 0);
        assert_int_equal(rs_draw_mesh(&fl, &view, &light, v, nv, t, nt, NULL, 0, 1, col, 0), 0);
        for (i = 0; i < 3 * np; i++) fd += fabs((double)fl.rgb[i] - im.rgb[i]);
        fd /= 3.0 * (double)n_in;
        print_message("  flat vs Gouraud: mean |diff| %.3f levels\n", fd);
        assert_true(fd < 4);
        rs_image_free(&fl);
    }
    rs_image_free(&im);
    free(v); free(t);
}

static uint32_t be32(const unsigned char *p) { return (uint32_t)p[0] << 24 | (uint32_t)p[1] << 16 | (uint32_t)p[2] << 8 | p[3]; }

/* Decode a PNG of ours with an independent reader: chunk CRCs by sio_crc32, the zlib stream by
   sio_inflate (which checks Adler-32), the Up filter undone; returns the pixels (malloc'd). */
static unsigned char *png_read(const unsigned char *png, size_t n, int *w, int *h)
{
    static const unsigned char sig[8] = {137, 80, 78, 71, 13, 10, 26, 10};
    size_t off = 8, zn = 0, got = 0, row, y, x;
    unsigned char *z = (unsigned char *)malloc(n), *raw, *px;
    int seen_end = 0;
    sio_error e;
    assert_non_null(z);
    assert_true(n > 8 && !memcmp(png, sig, 8));
    *w = *h = 0;
    while (off + 12 <= n) {
        uint32_t len = be32(png + off);
        const unsigned char *type = png + off + 4;
        assert_true(off + 12 + len <= n);
        assert_int_equal(sio_crc32(0, type, 4 + len), be32(png + off + 8 + len));
        if (!memcmp(type, "IHDR", 4)) {
            assert_int_equal(len, 13);
            *w = (int)be32(type + 4); *h = (int)be32(type + 8);
            assert_int_equal(type[12], 8); assert_int_equal(type[13], 2);
        } else if (!memcmp(type, "IDAT", 4)) {
            memcpy(z + zn, type + 4, len); zn += len;
        } else if (!memcmp(type, "IEND", 4)) {
            seen_end = 1;
        }
        off += 12 + len;
    }
    assert_true(seen_end && off == n && *w > 0 && *h > 0);
    row = 3 * (size_t)*w;
    raw = (unsigned char *)malloc((row + 1) * (size_t)*h + 1);
    assert_non_null(raw);
    assert_int_equal(sio_inflate(raw, (row + 1) * (size_t)*h + 1, &got, z, zn, SIO_INFLATE_ZLIB, NULL, &e), SIO_OK);
    assert_int_equal(got, (row + 1) * (size_t)*h);
    px = (unsigned char *)malloc(row * (size_t)*h);
    assert_non_null(px);
    for (y = 0; y < (size_t)*h; y++) {
        const unsigned char *r = raw + y * (row + 1);
        assert_int_equal(r[0], 2);
        for (x = 0; x < row; x++) px[y * row + x] = (unsigned char)(r[1 + x] + (y ? px[(y - 1) * row + x] : 0));
    }
    free(z); free(raw);
    return px;
}

static void test_png_roundtrip(void **state)
{
    static const int sizes[3][2] = {{1, 1}, {37, 5}, {200, 150}};
    int s;
    (void)state;
    for (s = 0; s < 3; s++) {
        int w = sizes[s][0], h = sizes[s][1], rw, rh, x, y;
        size_t n, np = 3 * (size_t)w * (size_t)h, i;
        unsigned char *rgb = (unsigned char *)malloc(np), *png, *back;
        uint64_t st = 12345u + (uint64_t)s;
        assert_non_null(rgb);
        for (y = 0; y < h; y++)   /* half noise (literals), half flat and gradient (matches) */
            for (x = 0; x < w; x++) {
                unsigned char *p = rgb + 3 * ((size_t)y * w + x);
                if (x < w / 2) { st = st * 6364136223846793005u + 1442695040888963407u; p[0] = (unsigned char)(st >> 56); p[1] = (unsigned char)(st >> 48); p[2] = (unsigned char)(st >> 40); }
                else { p[0] = (unsigned char)x; p[1] = (unsigned char)(y * 3); p[2] = 77; }
            }
        assert_int_equal(rs_png_encode(&png, &n, rgb, w, h), 0);
        back = png_read(png, n, &rw, &rh);
        assert_int_equal(rw, w); assert_int_equal(rh, h);
        for (i = 0; i < np; i++) if (back[i] != rgb[i]) break;
        assert_int_equal(i, np);
        print_message("  png %dx%d: %lu bytes (raw %lu)\n", w, h, (unsigned long)n, (unsigned long)np);
        free(rgb); free(png); free(back);
    }
    {   /* checksums against the standard check values */
        const unsigned char *s9 = (const unsigned char *)"123456789";
        assert_int_equal(sio_crc32(0, s9, 9), 0xCBF43926u);   /* the PNG chunks' CRC */
        assert_int_equal(rs_adler32(1, (const unsigned char *)"Wikipedia", 9), 0x11E60398u);
    }
    {
        char *b = rs_base64((const unsigned char *)"foobar", 6), *c = rs_base64((const unsigned char *)"fooba", 5), *d = rs_base64((const unsigned char *)"foob", 4);
        assert_string_equal(b, "Zm9vYmFy"); assert_string_equal(c, "Zm9vYmE="); assert_string_equal(d, "Zm9vYg==");
        free(b); free(c); free(d);
    }
    {
        unsigned char c0[3], c1[3];
        rs_viridis(0, c0); rs_viridis(1, c1);
        assert_int_equal(c0[0], 68); assert_int_equal(c0[2], 84); assert_int_equal(c1[0], 253); assert_int_equal(c1[1], 231);
    }
}


/* ------------------------------------------------------------ ssm build through the tool */
#define NB 4
static char g_in[NB + 1][300];

/* NB small bean meshes (1000 vertices, true surfaces of a synth population) and one corrupt file */
static void write_inputs(void)
{
    synth_population_params p;
    size_t i;
    FILE *f;
    memset(&p, 0, sizeof p);
    p.kind = SYNTH_BEAN; p.count = NB; p.seed = 5; p.target_vertices = 1000;
    for (i = 0; i < NB; i++) {
        synth_subject s;
        sio_mesh m;
        sio_error e;
        size_t k;
        assert_int_equal(synth_subject_generate(&p, i, 0, &s), SYNTH_OK);
        memset(&m, 0, sizeof m);
        m.nv = s.nv; m.nt = s.nt; m.t = s.tris;
        m.v = (double *)malloc(sizeof(double) * 3 * s.nv);
        assert_non_null(m.v);
        for (k = 0; k < 3 * s.nv; k++) m.v[k] = (double)s.verts[k];
        snprintf(g_in[i], sizeof g_in[i], "%s/in/bean%lu.vtk", g_dir, (unsigned long)i);
        assert_int_equal(sio_write_mesh_file(g_in[i], &m, SIO_AUTO, &e), SIO_OK);
        free(m.v);
        synth_subject_free(&s);
    }
    snprintf(g_in[NB], sizeof g_in[NB], "%s/in/corrupt.vtk", g_dir);
    f = fopen(g_in[NB], "w");
    assert_non_null(f);
    fputs("# vtk DataFile Version 3.0\nbroken\nASCII\nDATASET POLYDATA\nPOINTS 10 float\n1 2 3\n", f);
    fclose(f);
}

/* Runs ssm build (naive, fast placement) on the inputs; returns the exit status; the
   stderr+stdout log in g_dir/log<tag>.txt. */
static int run_build(const char *tag, const char *extra)
{
    char cmd[4096];
    size_t k, i;
    int st;
    k = (size_t)snprintf(cmd, sizeof cmd, "%s build --method naive --samples 200 --correspond-options \"--placement similarity --no-turn-search\""
                         " %s --out %s/out", tu_ssm_bin(), extra, g_dir);
    for (i = 0; i <= NB; i++) k += (size_t)snprintf(cmd + k, sizeof cmd - k, " %s", g_in[i]);
    snprintf(cmd + k, sizeof cmd - k, " >%s/log%s.txt 2>&1", g_dir, tag);
    st = system(cmd);
    assert_true(st != -1 && WIFEXITED(st));
    return WEXITSTATUS(st);
}

static char *read_text(const char *rel)
{
    char path[400];
    size_t n;
    snprintf(path, sizeof path, "%s/%s", g_dir, rel);
    return (char *)tu_read_file(path, &n);
}

static int has(const char *text, const char *needle)
{
    int r = text && strstr(text, needle) != NULL;
    if (!r) print_message("  missing: %s\n", needle);
    return r;
}

/* A corrupt input among good ones: the others complete, exit 1. Again: every finished subject is
   reused (the corrupt one is retried). An input touched: only it is redone. --exclude: the model
   before and after, and --augment the evaluation with artificial shapes. */
static void test_build_resume_failure(void **state)
{
    char path[400], *m, *log, *qc;
    struct stat st0, st1;
    (void)state;
    snprintf(path, sizeof path, "%s/in", g_dir);
    assert_int_equal(mkdir(path, 0777), 0);
    write_inputs();
    assert_int_equal(run_build("1", ""), 1);
    m = read_text("out/metrics.json");
    assert_true(has(m, "\"subjects\": 5, \"corresponded\": 4, \"failed\": 1, \"flagged\": 0, \"resumed\": 0"));
    free(m);
    snprintf(path, sizeof path, "%s/out/naive/bean2.vtk", g_dir);
    assert_int_equal(stat(path, &st0), 0);
    snprintf(path, sizeof path, "%s/out/naive/model.ssm", g_dir);
    assert_int_equal(stat(path, &st1), 0);
    qc = read_text("out/naive/qc.json");
    assert_true(has(qc, "\"name\": \"corrupt\", \"error\": "));
    free(qc);
    /* the same inputs again: nothing corresponded but the corrupt one */
    assert_int_equal(run_build("2", ""), 1);
    log = read_text("log2.txt");
    assert_true(has(log, "4 done before with the same inputs and options, 1 to correspond"));
    free(log);
    m = read_text("out/metrics.json");
    assert_true(has(m, "\"corresponded\": 4, \"failed\": 1, \"flagged\": 0, \"resumed\": 4"));
    free(m);
    snprintf(path, sizeof path, "%s/out/naive/bean2.vtk", g_dir);
    assert_int_equal(stat(path, &st1), 0);
    assert_true(st1.st_mtime == st0.st_mtime && st1.st_ino == st0.st_ino);   /* not rewritten */
    /* an input changed (rewritten with a new size): only it is redone; exclude bean3 */
    {
        FILE *f = fopen(g_in[1], "a");
        assert_non_null(f);
        fputs("\n", f);
        fclose(f);
    }
    assert_int_equal(run_build("3", "--exclude bean3 --augment ccbd --count 3"), 1);
    log = read_text("log3.txt");
    assert_true(has(log, "3 done before with the same inputs and options, 2 to correspond"));
    free(log);
    m = read_text("out/metrics.json");
    assert_true(has(m, "\"resumed\": 3"));
    assert_true(has(m, "\"excluded\": \"bean3\""));
    assert_non_null(strstr(m, "\"model_after_exclusion\": {\"shapes\": 3"));
    assert_non_null(strstr(m, "\"augmentation\": \"+ 3 ccbd\""));
    assert_non_null(strstr(m, "\"model_augmented\": {\"shapes\": 6"));
    free(m);
    snprintf(path, sizeof path, "%s/out/naive/after_exclusion/mean.vtk", g_dir);
    assert_int_equal(stat(path, &st1), 0);
    snprintf(path, sizeof path, "%s/out/naive/mode1_plus3.vtk", g_dir);
    assert_int_equal(stat(path, &st1), 0);
    {   /* the mean mesh carries the variance scalars */
        sio_mesh mm; sio_error e;
        memset(&mm, 0, sizeof mm);
        snprintf(path, sizeof path, "%s/out/naive/mean.vtk", g_dir);
        assert_int_equal(sio_read_mesh_file(&mm, path, &e), SIO_OK);
        assert_true(mm.nv > 100 && mm.nt > 100);
        sio_mesh_free(&mm);
        qc = read_text("out/naive/mean.vtk");
        assert_true(has(qc, "SCALARS variance double 1"));
        free(qc);
        qc = read_text("out/naive/maps/bean2.vtk");
        assert_true(has(qc, "SCALARS deviation_mm double 1"));
        free(qc);
    }
    {   /* the method directory's qc.json lists the model's meshes (not the excluded, not the failed)
           for ssm eval DIR; the build directory itself is refused with the method directories named */
        char args[1200], of[400], ef[400], *out, *err, *files;
        qc = read_text("out/naive/qc.json");
        files = qc ? strstr(qc, "\n  \"files\": [") : NULL;
        assert_non_null(files);
        assert_true(has(files, "\"bean2.vtk\""));
        assert_null(strstr(files, "bean3.vtk"));
        assert_null(strstr(files, "corrupt"));
        free(qc);
        snprintf(of, sizeof of, "%s/eval_out.txt", g_dir); snprintf(ef, sizeof ef, "%s/eval_err.txt", g_dir);
        snprintf(args, sizeof args, "eval --samples 20 %s/out/naive", g_dir);
        assert_int_equal(tu_run_ssm(args, of, ef, &out, &err), 0);
        assert_true(has(err, "ssm eval: 3 shapes"));
        free(out); free(err);
        snprintf(args, sizeof args, "eval --samples 20 %s/out", g_dir);
        assert_int_not_equal(tu_run_ssm(args, of, ef, &out, &err), 0);
        assert_true(has(err, "an ssm build directory; give one method's directory:"));
        assert_true(has(err, "/out/naive"));
        free(out); free(err);
    }
}

/* Decode an 8-bit RGB/RGBA PNG (any filter) with shape_io's inflate; returns the fraction of
   pixels differing from the top-left one, and *colourful the fraction of saturated pixels. */
static double png_nonblank(const unsigned char *png, size_t n, double *colourful)
{
    size_t off = 8, zn = 0, got = 0, row, y, x, bpp, w = 0, h = 0, diff = 0, sat = 0;
    unsigned char *z = (unsigned char *)malloc(n), *raw, *img;
    sio_error e;
    int ct = 0;
    assert_non_null(z);
    while (off + 12 <= n) {
        uint32_t len = be32(png + off);
        const unsigned char *t = png + off + 4;
        if (off + 12 + len > n) break;
        if (!memcmp(t, "IHDR", 4)) { w = be32(t + 4); h = be32(t + 8); assert_int_equal(t[12], 8); ct = t[13]; }
        else if (!memcmp(t, "IDAT", 4)) { memcpy(z + zn, t + 4, len); zn += len; }
        off += 12 + len;
    }
    assert_true(w > 0 && h > 0 && (ct == 2 || ct == 6));
    bpp = ct == 6 ? 4 : 3;
    row = bpp * w;
    raw = (unsigned char *)malloc((row + 1) * h);
    img = (unsigned char *)malloc(row * h);
    assert_non_null(raw); assert_non_null(img);
    assert_int_equal(sio_inflate(raw, (row + 1) * h, &got, z, zn, SIO_INFLATE_ZLIB, NULL, &e), SIO_OK);
    assert_int_equal(got, (row + 1) * h);
    for (y = 0; y < h; y++) {
        const unsigned char *r = raw + y * (row + 1) + 1;
        unsigned char *o = img + y * row, *u = y ? img + (y - 1) * row : NULL;
        int ft = raw[y * (row + 1)];
        for (x = 0; x < row; x++) {
            int a = x >= bpp ? o[x - bpp] : 0, b = u ? u[x] : 0, c = (u && x >= bpp) ? u[x - bpp] : 0, pr;
            switch (ft) {
            case 0: pr = 0; break;
            case 1: pr = a; break;
            case 2: pr = b; break;
            case 3: pr = (a + b) / 2; break;
            default: {
                int p = a + b - c, pa = abs(p - a), pb = abs(p - b), pc = abs(p - c);
                pr = pa <= pb && pa <= pc ? a : pb <= pc ? b : c;
            }
            }
            o[x] = (unsigned char)(r[x] + pr);
        }
    }
    for (y = 0; y < h; y++)
        for (x = 0; x < w; x++) {
            const unsigned char *p = img + y * row + x * bpp;
            int mx = p[0] > p[1] ? (p[0] > p[2] ? p[0] : p[2]) : (p[1] > p[2] ? p[1] : p[2]);
            int mn = p[0] < p[1] ? (p[0] < p[2] ? p[0] : p[2]) : (p[1] < p[2] ? p[1] : p[2]);
            if (memcmp(p, img, 3)) diff++;
            if (mx - mn > 60) sat++;
        }
    free(z); free(raw); free(img);
    *colourful = (double)sat / (double)(w * h);
    return (double)diff / (double)(w * h);
}


/* --groupwise 1: the meshes are `ssm correspond --groupwise 1`'s with the same template and
   options, byte for byte; a rerun resumes every subject; one input touched redoes them all
   (each depends on every input through the template round). */
static void test_build_groupwise(void **state)
{
    char cmd[4096], a[400], b[400];
    size_t k, i, na, nb;
    int st;
    unsigned char *ma, *mb;
    char *m;
    (void)state;
    k = (size_t)snprintf(cmd, sizeof cmd, "%s build --method naive --samples 200 --groupwise 1 --correspond-options \"--placement similarity --no-turn-search\""
                         " --out %s/gw %s %s %s %s >%s/loggw1.txt 2>&1", tu_ssm_bin(), g_dir, g_in[0], g_in[1], g_in[2], g_in[3], g_dir);
    assert_true(k < sizeof cmd);
    st = system(cmd);
    assert_true(st != -1 && WIFEXITED(st) && WEXITSTATUS(st) == 0);
    snprintf(cmd, sizeof cmd, "%s correspond --method naive --template %s --groupwise 1 --jobs 1 --placement similarity --no-turn-search"
             " --quiet --out %s/gwc %s %s %s %s >%s/loggwc.txt 2>&1", tu_ssm_bin(), g_in[0], g_dir, g_in[0], g_in[1], g_in[2], g_in[3], g_dir);
    st = system(cmd);
    assert_true(st != -1 && WIFEXITED(st) && WEXITSTATUS(st) == 0);
    for (i = 0; i < NB; i++) {
        snprintf(a, sizeof a, "%s/gw/naive/bean%lu.vtk", g_dir, (unsigned long)i);
        snprintf(b, sizeof b, "%s/gwc/bean%lu.vtk", g_dir, (unsigned long)i);
        ma = tu_read_file(a, &na); mb = tu_read_file(b, &nb);
        assert_non_null(ma); assert_non_null(mb);
        assert_int_equal(na, nb);
        assert_memory_equal(ma, mb, na);
        free(ma); free(mb);
    }
    m = read_text("gw/naive/qc.json");
    assert_true(has(m, "\"pairwise\": false, \"groupwise\": 1"));
    free(m);
    k = (size_t)snprintf(cmd, sizeof cmd, "%s build --method naive --samples 200 --groupwise 1 --correspond-options \"--placement similarity --no-turn-search\""
                         " --out %s/gw %s %s %s %s >%s/loggw2.txt 2>&1", tu_ssm_bin(), g_dir, g_in[0], g_in[1], g_in[2], g_in[3], g_dir);
    st = system(cmd);
    assert_true(st != -1 && WIFEXITED(st) && WEXITSTATUS(st) == 0);
    m = read_text("gw/metrics.json");
    assert_true(has(m, "\"corresponded\": 4, \"failed\": 0, \"flagged\": 0, \"resumed\": 4"));
    free(m);
    /* one input changed (a new size): every subject is redone */
    {
        FILE *f = fopen(g_in[2], "a");
        assert_non_null(f);
        fputs("\n", f);
        fclose(f);
    }
    st = system(cmd);
    assert_true(st != -1 && WIFEXITED(st) && WEXITSTATUS(st) == 0);
    m = read_text("gw/metrics.json");
    assert_true(has(m, "\"corresponded\": 4, \"failed\": 0, \"flagged\": 0, \"resumed\": 0"));
    free(m);
}

/* report.html in headless Chromium: no console message, a screenshot that is not blank and shows
   the colour-mapped pictures. Needs the previous test's report. */
static void test_report_chromium(void **state)
{
    char cmd[4096], shot[400], logp[400], udir[400], *log;
    unsigned char *png;
    size_t n;
    double nonblank, colourful;
    int st;
    (void)state;
    if (tu_sanitized()) { print_message("  skipped under the sanitizers (Chromium is not the code under test; the plain run covers it)\n"); skip(); }
    if (system("command -v chromium >/dev/null 2>&1") != 0) {
        print_message("  skipped: chromium is not installed (apt-get install -y chromium)\n");
        skip();
    }
    snprintf(shot, sizeof shot, "%s/shot.png", g_dir);
    snprintf(logp, sizeof logp, "%s/chromium.log", g_dir);
    snprintf(udir, sizeof udir, "%s/chromium-profile", g_dir);
    assert_int_equal(mkdir(udir, 0700), 0);
    snprintf(cmd, sizeof cmd,
             "timeout 90 chromium --headless --no-sandbox --disable-gpu --no-first-run --disable-background-networking --disable-dev-shm-usage "
             "--user-data-dir=%s --enable-logging=stderr --v=0 --screenshot=%s --window-size=1200,2400 "
             "file://%s/out/report.html >%s 2>&1", udir, shot, g_dir, logp);
    st = system(cmd);
    assert_true(st != -1 && WIFEXITED(st));
    log = read_text("chromium.log");
    assert_non_null(log);
    if (strstr(log, ":CONSOLE") || strstr(log, "Uncaught")) {
        print_message("%s\n", log);
        fail_msg("console messages from report.html");
    }
    free(log);
    png = tu_read_file(shot, &n);
    assert_non_null(png);
    nonblank = png_nonblank(png, n, &colourful);
    print_message("  screenshot: %.1f%% non-background pixels, %.1f%% colour-mapped\n", 100 * nonblank, 100 * colourful);
    assert_true(nonblank > 0.05);
    assert_true(colourful > 0.01);
    free(png);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_raster_sphere),
        cmocka_unit_test(test_png_roundtrip),
        cmocka_unit_test(test_build_resume_failure),
        cmocka_unit_test(test_build_groupwise),
        cmocka_unit_test(test_report_chromium),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
