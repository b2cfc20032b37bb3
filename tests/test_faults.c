/* Truncation and fault injection (issue 16, item 5), and regressions found by the fuzzers.
   1. Every proper prefix of a valid sample of each format shape_io.h reads fails with an error
      code (no crash under ASan: each prefix sits in an exact-size heap copy), leaking nothing.
   2. Every allocating call of every header, through the caller-allocator argument: allocation
      number k fails, for k = 0, 1, ... until the call succeeds without a failed allocation;
      each failing run must return the out-of-memory code (-2 under every prefix), free every
      allocation it made (allocations counted against frees, and cmocka's own leak check),
      and leave the caller's inputs byte-identical (in-place arguments: identical after a
      failed call). synth.h has no allocator struct: its SYNTH_MALLOC goes to tu_malloc. */
#include "test_util.h"

#define SYNTH_MALLOC(n, u) ((void)(u), tu_malloc(n))
#define SYNTH_FREE(p, u) ((void)(u), test_free(p))
#define SIMPLEX_MESH_IMPLEMENTATION
#include "simplex_mesh.h"
#define VFC_IMPLEMENTATION
#include "vfc.h"
#define GMM_REG_IMPLEMENTATION
#include "gmm_reg.h"
#define SSM_PCA_IMPLEMENTATION
#include "ssm_pca.h"
#define SPH_DEMONS_IMPLEMENTATION
#include "sph_demons.h"
#define CCBD_IMPLEMENTATION
#include "ccbd.h"
#define SHAPE_IO_IMPLEMENTATION
#include "shape_io.h"
#define SYNTH_IMPLEMENTATION
#include "synth.h"

#define NOMEM (-2)   /* X_ERR_NOMEM, the same number under every prefix */

/* ------------------------------------------------------------------ the failing allocator */
typedef struct fa { long fail_at, count, live; } fa;
static void *fa_alloc(size_t n, void *u)
{
    fa *s = (fa *)u; void *p;
    long k = s->count++;
    if (s->fail_at >= 0 && k == s->fail_at) return NULL;
    p = _test_malloc(n ? n : 1, __FILE__, __LINE__);
    if (p) s->live++;
    return p;
}
static void fa_free(void *p, void *u) { if (p) { ((fa *)u)->live--; _test_free(p, __FILE__, __LINE__); } }
/* every header's allocator struct is {alloc, free, user} */
#define FA_INIT(a, st) ((a).alloc = fa_alloc, (a).free = fa_free, (a).user = (st))

/* A buffer the call must not change (const input) or may change only when it succeeds (inout). */
typedef struct buf { void *p; size_t n; int inout; } buf;
typedef int (*fa_call)(void *ctx, fa *st);   /* runs the call (freeing what it returned) */

static void fa_run(const char *name, fa_call f, void *ctx, buf *b, size_t nb)
{
    unsigned char *snap[8]; size_t i; long k; int r;
    assert_true(nb <= 8);
    for (i = 0; i < nb; ++i) { snap[i] = (unsigned char *)malloc(b[i].n ? b[i].n : 1); memcpy(snap[i], b[i].p, b[i].n); }
    for (k = 0;; ++k) {
        fa st; st.fail_at = k; st.count = 0; st.live = 0;
        for (i = 0; i < nb; ++i) if (b[i].inout) memcpy(b[i].p, snap[i], b[i].n);
        r = f(ctx, &st);
        if (st.live != 0) { print_error("%s: k = %ld: %ld allocation(s) not freed (result %d)\n", name, k, st.live, r); fail(); }
        if (st.count <= k) {   /* nothing failed: the call's own result */
            if (k == 0) { print_error("%s: allocates nothing\n", name); fail(); }
            if (r != 0) { print_error("%s: fails (%d) with no allocation failure\n", name, r); fail(); }
            break;
        }
        if (r != NOMEM) { print_error("%s: allocation %ld of %ld failed, result %d (want %d)\n", name, k, st.count, r, NOMEM); fail(); }
        for (i = 0; i < nb; ++i)
            if (memcmp(b[i].p, snap[i], b[i].n) != 0) { print_error("%s: k = %ld changed input %zu\n", name, k, i); fail(); }
        if (k > 20000) { print_error("%s: more than 20000 allocations\n", name); fail(); }
    }
    for (i = 0; i < nb; ++i) {
        if (!b[i].inout && memcmp(b[i].p, snap[i], b[i].n) != 0) { print_error("%s: a successful call changed const input %zu\n", name, i); fail(); }
        free(snap[i]);
    }
}

/* ------------------------------------------------------------------ shared inputs */
/* a closed genus-0 mesh: synth.h's ellipsoid base shape (162 vertices, 320 triangles) */
#define NV 162
#define NT 320
static double g_v[3 * NV]; static uint32_t g_t[3 * NT];
static double g_v2[3 * NV];   /* the same mesh, moved and bent a little */
/* a 12^3 ball mask (u8) and its float twin */
#define GN 12
static uint8_t g_mask[GN * GN * GN]; static float g_fmask[GN * GN * GN];
static smesh_grid g_grid, g_fgrid;
static void setup_inputs(void)
{
    synth_population_params p; size_t nv, nt, i, x, y, z;
    memset(&p, 0, sizeof p);
    p.kind = SYNTH_ELLIPSOID; p.target_vertices = NV;
    assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_OK);
    assert_int_equal(nv, NV); assert_int_equal(nt, NT);
    assert_int_equal(synth_base_mesh(&p, g_v, g_t), SYNTH_OK);
    for (i = 0; i < NV; ++i) {
        g_v2[3 * i] = 1.05 * g_v[3 * i] + 0.4; g_v2[3 * i + 1] = g_v[3 * i + 1] - 0.3;
        g_v2[3 * i + 2] = 0.97 * g_v[3 * i + 2] + 0.02 * g_v[3 * i] * g_v[3 * i];
    }
    for (z = 0; z < GN; ++z) for (y = 0; y < GN; ++y) for (x = 0; x < GN; ++x) {
        double dx = (double)x - 5.5, dy = (double)y - 5.2, dz = (double)z - 5.8;
        size_t k = (z * GN + y) * GN + x;
        g_mask[k] = dx * dx + 1.4 * dy * dy + dz * dz < 16.0;
        g_fmask[k] = (float)g_mask[k];
    }
    g_mask[0] = 1;   /* a second component */
    memset(&g_grid, 0, sizeof g_grid);
    g_grid.data = g_mask; g_grid.type = SMESH_U8; g_grid.dims[0] = g_grid.dims[1] = g_grid.dims[2] = GN;
    g_grid.spacing[0] = 1; g_grid.spacing[1] = 1.2; g_grid.spacing[2] = 0.9;
    g_fgrid = g_grid; g_fgrid.data = g_fmask; g_fgrid.type = SMESH_F32;
}

/* ================================================================== 1. truncation (shape_io.h) */
/* What a proper prefix may be. A text format's last number cut short is still a number
   ("17" -> "1"), so prefixes that end inside the last token are not required to fail (text != 0:
   the start of the last token, trailing white space ignored); a prefix that is itself a
   complete, smaller file (OBJ has no counts; a VTK file without its POLYGONS section is a point
   set) may be read, but must then give fewer vertices or triangles than the whole file. Every
   other proper prefix must fail. */
static size_t last_token_start(const unsigned char *d, size_t n, int text)
{
    if (text == 2) {   /* the last line (ASCII STL: the name after endsolid is optional) */
        while (n > 0 && (d[n - 1] == '\n' || d[n - 1] == '\r')) --n;
        while (n > 0 && d[n - 1] != '\n') --n;
        return n + 7;   /* a prefix holding all of "endsolid" may be read */
    }
    while (n > 0 && (d[n - 1] == ' ' || d[n - 1] == '\n' || d[n - 1] == '\r' || d[n - 1] == '\t')) --n;
    while (n > 0 && !(d[n - 1] == ' ' || d[n - 1] == '\n' || d[n - 1] == '\r' || d[n - 1] == '\t')) --n;
    return n;
}
/* binary formats: a trailing newline after the data (VTK writes one) is not content */
static size_t content_end(const unsigned char *d, size_t n) { while (n > 0 && (d[n - 1] == '\n' || d[n - 1] == ' ')) --n; return n; }
static size_t g_smaller;   /* prefixes read as a complete smaller file (reported) */
static void truncate_mesh(const char *what, const void *file, size_t n, sio_format fmt, int text)
{
    size_t k, tok = text ? last_token_start((const unsigned char *)file, n, text) : content_end((const unsigned char *)file, n) - 1, fnv, fnt; sio_error err; sio_mesh m;
    sio_allocator a; fa st; size_t smaller0 = g_smaller;
    assert_int_equal(sio_read_mesh_mem(&m, file, n, fmt, &err), SIO_OK);
    fnv = m.nv; fnt = m.nt; sio_mesh_free(&m);
    for (k = 0; k < n; ++k) {
        unsigned char *c = (unsigned char *)malloc(k ? k : 1); int r;
        memcpy(c, file, k);
        st.fail_at = -1; st.count = st.live = 0; FA_INIT(a, &st);
        r = sio_read_mesh_mem_ex(&m, c, k, fmt, &err, &a);
        if (r == SIO_OK) {
            int smaller = m.nv < fnv || m.nt < fnt;
            sio_mesh_free(&m);
            if (smaller) g_smaller++;
            else if (k <= tok) { print_error("%s: prefix of %zu of %zu bytes read as the whole mesh\n", what, k, n); fail(); }
        }
        if (st.live != 0) { print_error("%s: prefix %zu leaked %ld\n", what, k, st.live); fail(); }
        free(c);
    }
    if (g_smaller > smaller0)
        print_message("  %s%s: %zu of %zu prefixes read as a complete smaller mesh\n", what, fmt == SIO_AUTO ? " (auto)" : "",
                      g_smaller - smaller0, n);
}
static void truncate_volume(const char *what, const void *file, size_t n, int text)
{
    size_t k, tok = text ? last_token_start((const unsigned char *)file, n, text) : content_end((const unsigned char *)file, n) - 1; sio_error err; sio_volume v;
    sio_allocator a; fa st;
    assert_int_equal(sio_read_volume_mem(&v, file, n, &err), SIO_OK);
    sio_volume_free(&v);
    for (k = 0; k < n; ++k) {
        unsigned char *c = (unsigned char *)malloc(k ? k : 1); int r;
        memcpy(c, file, k);
        st.fail_at = -1; st.count = st.live = 0; FA_INIT(a, &st);
        r = sio_read_volume_mem_ex(&v, c, k, &err, &a);
        if (r == SIO_OK) {
            sio_volume_free(&v);
            if (k <= tok) { print_error("%s: prefix of %zu of %zu bytes accepted\n", what, k, n); fail(); }
        }
        if (st.live != 0) { print_error("%s: prefix %zu leaked %ld\n", what, k, st.live); fail(); }
        free(c);
    }
}

static sio_mesh sample_mesh(void)
{
    static double P[3 * 6] = {0, 0, 1, 1, 0, 0, 0, 1, 0, -1, 0, 0, 0, -1, 0, 0, 0, -1};
    static uint32_t T[3 * 8] = {0, 1, 2, 0, 2, 3, 0, 3, 4, 0, 4, 1, 5, 2, 1, 5, 3, 2, 5, 4, 3, 5, 1, 4};
    sio_mesh m; size_t i;
    memset(&m, 0, sizeof m);
    m.nv = 6; m.nt = 8;
    m.v = (sio_real *)malloc(sizeof(sio_real) * 18); m.t = (uint32_t *)malloc(sizeof T);
    for (i = 0; i < 18; ++i) m.v[i] = (sio_real)(P[i] * 1.25 + 0.125 * (double)i);
    memcpy(m.t, T, sizeof T);
    return m;
}

static void test_truncated_meshes(void **state)
{
    static const struct { sio_format f; const char *name; int text; } fm[] = {
        {SIO_VTK, "vtk", 0}, {SIO_VTK_ASCII, "vtk ascii", 1}, {SIO_PLY, "ply", 0}, {SIO_PLY_ASCII, "ply ascii", 1},
        {SIO_STL, "stl", 0}, {SIO_STL_ASCII, "stl ascii", 2}, {SIO_OBJ, "obj", 1}, {SIO_OFF, "off", 1}};
    sio_mesh m = sample_mesh(); size_t i; sio_error err;
    (void)state;
    for (i = 0; i < sizeof fm / sizeof fm[0]; ++i) {
        void *out; size_t n;
        assert_int_equal(sio_write_mesh_mem(&out, &n, &m, fm[i].f, &err), SIO_OK);
        truncate_mesh(fm[i].name, out, n, fm[i].f, fm[i].text);
        truncate_mesh(fm[i].name, out, n, SIO_AUTO, fm[i].text);
        sio_free(out);
    }
    free(m.v); free(m.t);
}

static void test_truncated_volumes(void **state)
{
    sio_volume v; void *out; size_t n, i; sio_error err;
    float data[5 * 4 * 3];
    /* MetaImage and NRRD samples, as a user writes them (LOCAL / attached data) */
    static const char mha[] = "ObjectType = Image\nNDims = 3\nDimSize = 2 2 2\nElementType = MET_SHORT\n"
                              "ElementByteOrderMSB = True\nElementSpacing = 0.5 1 2\nOffset = 1 2 3\n"
                              "ElementDataFile = LOCAL\n\0\1\0\2\0\3\0\4\0\5\0\6\0\7\0\10";
    static const char nrrd_raw[] = "NRRD0004\ntype: short\ndimension: 3\nsizes: 2 2 2\nspacings: 1 2 3\n"
                                   "endian: little\nencoding: raw\n\n\1\0\2\0\3\0\4\0\5\0\6\0\7\0\10\0";
    static const char nrrd_ascii[] = "NRRD0004\ntype: int\ndimension: 3\nsizes: 2 2 2\nencoding: ascii\n\n"
                                     "10 11 12 13\n14 15 16 17\n";
    (void)state;
    memset(&v, 0, sizeof v);
    v.nx = 5; v.ny = 4; v.nz = 3; v.data = data;
    for (i = 0; i < 60; ++i) data[i] = (float)(i % 7);
    v.spacing[0] = 0.8; v.spacing[1] = 1; v.spacing[2] = 1.5;
    v.direction[0] = v.direction[4] = v.direction[8] = 1;
    /* NIfTI, uncompressed and gzip */
    assert_int_equal(sio_write_nifti_mem(&out, &n, &v, 16, 0, &err), SIO_OK);
    truncate_volume("nifti", out, n, 0);
    sio_free(out);
    assert_int_equal(sio_write_nifti_mem(&out, &n, &v, 4, 1, &err), SIO_OK);
    truncate_volume("nifti gzip", out, n, 0);
    sio_free(out);
    truncate_volume("metaimage", mha, sizeof mha - 1, 0);
    truncate_volume("nrrd raw", nrrd_raw, sizeof nrrd_raw - 1, 0);
    truncate_volume("nrrd ascii", nrrd_ascii, sizeof nrrd_ascii - 1, 1);
    {   /* NRRD gzip: the raw sample's data through sio_gzip_mem */
        void *gz; size_t gn; char *f; size_t hl;
        static const char hdr[] = "NRRD0004\ntype: short\ndimension: 3\nsizes: 2 2 2\nendian: little\nencoding: gzip\n\n";
        assert_int_equal(sio_gzip_mem(&gz, &gn, nrrd_raw + sizeof nrrd_raw - 17, 16, &err), SIO_OK);
        hl = sizeof hdr - 1;
        f = (char *)malloc(hl + gn);
        memcpy(f, hdr, hl); memcpy(f + hl, gz, gn);
        truncate_volume("nrrd gzip", f, hl + gn, 0);
        free(f); sio_free(gz);
    }
}

static void test_truncated_inflate(void **state)
{
    static unsigned char text[600], out[1024];
    void *gz; size_t gn, k, got, i; sio_error err;
    (void)state;
    for (i = 0; i < sizeof text; ++i) text[i] = (unsigned char)("shapekit truncation "[i % 20] + (i / 97));
    assert_int_equal(sio_gzip_mem(&gz, &gn, text, sizeof text, &err), SIO_OK);
    assert_int_equal(sio_inflate(out, sizeof out, &got, gz, gn, SIO_INFLATE_GZIP, NULL, &err), SIO_OK);
    assert_int_equal(got, sizeof text);
    for (k = 0; k < gn; ++k) {
        unsigned char *c = (unsigned char *)malloc(k ? k : 1);
        memcpy(c, gz, k);
        assert_int_not_equal(sio_inflate(out, sizeof out, &got, c, k, SIO_INFLATE_GZIP, NULL, &err), SIO_OK);
        assert_int_not_equal(sio_inflate(out, sizeof out, &got, c, k, SIO_INFLATE_AUTO, NULL, &err), SIO_OK);
        free(c);
    }
    sio_free(gz);
}

/* ================================================================== 2. fault injection */
/* ---- shape_io.h ---- */
typedef struct io_ctx { const void *data; size_t n; sio_format fmt; const sio_mesh *m; const sio_volume *v; int gz; } io_ctx;
static int io_read_mesh(void *c, fa *st)
{
    io_ctx *x = (io_ctx *)c; sio_allocator a; sio_mesh m; sio_error e; int r; FA_INIT(a, st);
    r = sio_read_mesh_mem_ex(&m, x->data, x->n, x->fmt, &e, &a);
    if (r == SIO_OK) sio_mesh_free(&m);
    return r;
}
static int io_write_mesh(void *c, fa *st)
{
    io_ctx *x = (io_ctx *)c; sio_allocator a; void *out; size_t n; sio_error e; int r; FA_INIT(a, st);
    r = sio_write_mesh_mem_ex(&out, &n, x->m, x->fmt, &e, &a);
    if (r == SIO_OK) sio_free_ex(out, &a);
    return r;
}
static int io_read_volume(void *c, fa *st)
{
    io_ctx *x = (io_ctx *)c; sio_allocator a; sio_volume v; sio_error e; int r; FA_INIT(a, st);
    r = sio_read_volume_mem_ex(&v, x->data, x->n, &e, &a);
    if (r == SIO_OK) sio_volume_free(&v);
    return r;
}
static int io_write_nifti(void *c, fa *st)
{
    io_ctx *x = (io_ctx *)c; sio_allocator a; void *out; size_t n; sio_error e; int r; FA_INIT(a, st);
    r = sio_write_nifti_mem_ex(&out, &n, x->v, 16, x->gz, &e, &a);
    if (r == SIO_OK) sio_free_ex(out, &a);
    return r;
}
static int io_gzip(void *c, fa *st)
{
    io_ctx *x = (io_ctx *)c; sio_allocator a; void *out; size_t n; sio_error e; int r; FA_INIT(a, st);
    r = sio_gzip_mem_ex(&out, &n, x->data, x->n, &e, &a);
    if (r == SIO_OK) sio_free_ex(out, &a);
    return r;
}
static int io_read_mesh_file(void *c, fa *st)
{
    io_ctx *x = (io_ctx *)c; sio_allocator a; sio_mesh m; sio_error e; int r; FA_INIT(a, st);
    r = sio_read_mesh_file_ex(&m, (const char *)x->data, &e, &a);
    if (r == SIO_OK) sio_mesh_free(&m);
    return r;
}
static int io_write_mesh_file(void *c, fa *st)
{
    io_ctx *x = (io_ctx *)c; sio_allocator a; sio_error e; FA_INIT(a, st);
    return sio_write_mesh_file_ex((const char *)x->data, x->m, x->fmt, &e, &a);
}
static int io_read_volume_file(void *c, fa *st)
{
    io_ctx *x = (io_ctx *)c; sio_allocator a; sio_volume v; sio_error e; int r; FA_INIT(a, st);
    r = sio_read_volume_file_ex(&v, (const char *)x->data, &e, &a);
    if (r == SIO_OK) sio_volume_free(&v);
    return r;
}
static int io_write_nifti_file(void *c, fa *st)
{
    io_ctx *x = (io_ctx *)c; sio_allocator a; sio_error e; FA_INIT(a, st);
    return sio_write_nifti_file_ex((const char *)x->data, x->v, 16, x->gz, &e, &a);
}

static void test_faults_shape_io(void **state)
{
    sio_format f; sio_mesh m = sample_mesh(); sio_volume v; float data[24]; io_ctx c; sio_error err; size_t i;
    buf b[2];
    (void)state;
    memset(&v, 0, sizeof v);
    v.nx = 4; v.ny = 3; v.nz = 2; v.data = data; v.spacing[0] = v.spacing[1] = v.spacing[2] = 1;
    v.direction[0] = v.direction[4] = v.direction[8] = 1;
    for (i = 0; i < 24; ++i) data[i] = (float)i;
    memset(&c, 0, sizeof c); c.m = &m; c.v = &v;
    b[0].p = m.v; b[0].n = 18 * sizeof(sio_real); b[0].inout = 0;
    b[1].p = m.t; b[1].n = 24 * sizeof(uint32_t); b[1].inout = 0;
    for (f = SIO_VTK; f <= SIO_OFF; f = (sio_format)(f + 1)) {
        void *out; size_t n; buf fb;
        c.fmt = f;
        fa_run("sio_write_mesh_mem_ex", io_write_mesh, &c, b, 2);
        assert_int_equal(sio_write_mesh_mem(&out, &n, &m, f, &err), SIO_OK);
        c.data = out; c.n = n; fb.p = out; fb.n = n; fb.inout = 0;
        fa_run("sio_read_mesh_mem_ex", io_read_mesh, &c, &fb, 1);
        sio_free(out);
    }
    b[0].p = data; b[0].n = sizeof data;
    for (c.gz = 0; c.gz <= 1; ++c.gz) {
        void *out; size_t n; buf fb;
        fa_run("sio_write_nifti_mem_ex", io_write_nifti, &c, b, 1);
        assert_int_equal(sio_write_nifti_mem(&out, &n, &v, 16, c.gz, &err), SIO_OK);
        c.data = out; c.n = n; fb.p = out; fb.n = n; fb.inout = 0;
        fa_run("sio_read_volume_mem_ex (nifti)", io_read_volume, &c, &fb, 1);
        sio_free(out);
    }
    {   /* NRRD gzip and MetaImage through the volume reader */
        static const char mha[] = "ObjectType = Image\nNDims = 3\nDimSize = 2 2 1\nElementType = MET_UCHAR\n"
                                  "ElementDataFile = LOCAL\n\1\2\3\4";
        buf fb; fb.p = (void *)mha; fb.n = sizeof mha - 1; fb.inout = 0;
        c.data = mha; c.n = sizeof mha - 1;
        fa_run("sio_read_volume_mem_ex (mha)", io_read_volume, &c, &fb, 1);
        c.data = data; c.n = sizeof data;
        fa_run("sio_gzip_mem_ex", io_gzip, &c, b, 1);
    }
    {   /* the file forms */
        const char *pm = tu_tmp_path("faults.vtk"), *pv = tu_tmp_path("faults.nii.gz");
        c.fmt = SIO_VTK; c.data = pm;
        b[0].p = m.v; b[0].n = 18 * sizeof(sio_real);
        fa_run("sio_write_mesh_file_ex", io_write_mesh_file, &c, b, 2);
        fa_run("sio_read_mesh_file_ex", io_read_mesh_file, &c, b, 2);
        c.data = pv; c.gz = 1; b[0].p = data; b[0].n = sizeof data;
        fa_run("sio_write_nifti_file_ex", io_write_nifti_file, &c, b, 1);
        fa_run("sio_read_volume_file_ex", io_read_volume_file, &c, b, 1);
        remove(pm); remove(pv);
    }
    free(m.v); free(m.t);
}

/* ---- simplex_mesh.h ---- */
typedef struct sm_ctx { smesh_real *pts; size_t np; uint32_t *tris; size_t nt; smesh_simplex *s; double *ref; uint8_t *mask; } sm_ctx;
static int sm_mc(void *c, fa *st)
{
    smesh_allocator a; smesh_trimesh m; int r; (void)c; FA_INIT(a, st);
    r = smesh_mc(&m, &g_grid, NULL, &a);
    if (r == SMESH_OK) smesh_trimesh_free(&m);
    return r;
}
static int sm_taubin(void *c, fa *st)
{
    sm_ctx *x = (sm_ctx *)c; smesh_allocator a; FA_INIT(a, st);
    return smesh_taubin(x->pts, x->np, x->tris, x->nt, NULL, &a);
}
static int sm_dual(void *c, fa *st)
{
    sm_ctx *x = (sm_ctx *)c; smesh_allocator a; smesh_simplex s; int r; FA_INIT(a, st);
    r = smesh_dual(&s, x->pts, x->np, x->tris, x->nt, &a);
    if (r == SMESH_OK) smesh_simplex_free(&s);
    return r;
}
static int sm_to_tri(void *c, fa *st)
{
    sm_ctx *x = (sm_ctx *)c; smesh_allocator a; smesh_trimesh m; int r; FA_INIT(a, st);
    r = smesh_simplex_to_trimesh(&m, x->s, SMESH_TRI_FAN, &a);
    if (r == SMESH_OK) smesh_trimesh_free(&m);
    return r;
}
static int sm_evolve(void *c, fa *st)
{
    sm_ctx *x = (sm_ctx *)c; smesh_allocator a; smesh_evolve_params p; smesh_grid e = g_fgrid; FA_INIT(a, st);
    memset(&p, 0, sizeof p); p.max_iterations = 2; p.window = 3;
    return smesh_evolve(x->s, &e, &p, NULL, &a);
}
static int sm_components(void *c, fa *st)
{
    sm_ctx *x = (sm_ctx *)c; smesh_allocator a; smesh_cc_info i; FA_INIT(a, st);
    return smesh_components(x->mask, g_grid.dims, g_grid.spacing, NULL, &i, &a);
}
static int sm_fill(void *c, fa *st)
{
    sm_ctx *x = (sm_ctx *)c; smesh_allocator a; size_t n; FA_INIT(a, st);
    return smesh_fill_cavities(x->mask, g_grid.dims, 6, &n, &a);
}
static int sm_morph(void *c, fa *st)
{
    sm_ctx *x = (sm_ctx *)c; smesh_allocator a; FA_INIT(a, st);
    return smesh_morph(x->mask, g_grid.dims, g_grid.spacing, SMESH_CLOSE, 1.5, &a);
}
static int sm_antialias(void *c, fa *st)
{
    smesh_allocator a; float *f = NULL; smesh_aa_params p; int r; (void)c; FA_INIT(a, st);
    memset(&p, 0, sizeof p); p.method = SMESH_AA_SDF;
    r = smesh_antialias(&f, g_mask, g_grid.dims, g_grid.spacing, &p, &a);
    if (r == SMESH_OK) smesh_free_ex(f, &a);
    return r;
}
static int sm_resample(void *c, fa *st)
{
    smesh_allocator a; smesh_grid o; int r; (void)c; FA_INIT(a, st);
    r = smesh_resample(&o, &g_fgrid, 0.7, &a);
    if (r == SMESH_OK) smesh_grid_free(&o);
    return r;
}
static int sm_crop(void *c, fa *st)
{
    smesh_allocator a; smesh_grid o; int r; (void)c; FA_INIT(a, st);
    r = smesh_crop(&o, &g_grid, 1.0, &a);
    if (r == SMESH_OK) smesh_grid_free(&o);
    return r;
}
static int sm_topology(void *c, fa *st)
{
    sm_ctx *x = (sm_ctx *)c; smesh_allocator a; smesh_topology t; FA_INIT(a, st);
    return smesh_mesh_topology(&t, x->tris, x->nt, x->np, &a);
}
static int sm_refine(void *c, fa *st)
{
    sm_ctx *x = (sm_ctx *)c; smesh_allocator a; size_t moved; FA_INIT(a, st);
    return smesh_refine_to_level(x->s, &g_fgrid, 0.5, 2.0, &moved, &a);
}
static int sm_unfold(void *c, fa *st)
{
    sm_ctx *x = (sm_ctx *)c; smesh_allocator a; size_t left; FA_INIT(a, st);
    return smesh_unfold(x->s, x->ref, 2, &left, &a);
}
static int sm_genus0(void *c, fa *st)
{
    smesh_allocator a; smesh_trimesh m; smesh_g0_params p; int r; (void)c; FA_INIT(a, st);
    memset(&p, 0, sizeof p); p.method = SMESH_G0_ESCALATE;
    r = smesh_genus0_surface(&m, &g_grid, &p, NULL, &a);
    if (r == SMESH_OK) smesh_trimesh_free(&m);
    return r;
}
static int sm_distance(void *c, fa *st)
{
    sm_ctx *x = (sm_ctx *)c; smesh_allocator a; double mean, mx; FA_INIT(a, st);
    return smesh_surface_distance(&mean, &mx, x->pts, x->np, x->pts, x->np, x->tris, x->nt, &a);
}

static void test_faults_simplex_mesh(void **state)
{
    smesh_trimesh m; smesh_simplex s; sm_ctx c; buf b[4]; double *ref; size_t i; uint8_t mask[GN * GN * GN];
    (void)state;
    assert_int_equal(smesh_mc(&m, &g_grid, NULL, NULL), SMESH_OK);
    memset(&c, 0, sizeof c);
    c.pts = m.points; c.np = m.n_points; c.tris = m.tris; c.nt = m.n_tris;
    b[0].p = m.points; b[0].n = 3 * m.n_points * sizeof(smesh_real); b[0].inout = 0;
    b[1].p = m.tris; b[1].n = 3 * m.n_tris * sizeof(uint32_t); b[1].inout = 0;
    fa_run("smesh_mc", sm_mc, &c, b + 1, 0);
    fa_run("smesh_dual", sm_dual, &c, b, 2);
    fa_run("smesh_mesh_topology", sm_topology, &c, b, 2);
    fa_run("smesh_surface_distance", sm_distance, &c, b, 2);
    b[0].inout = 1;
    fa_run("smesh_taubin", sm_taubin, &c, b, 2);
    assert_int_equal(smesh_dual(&s, m.points, m.n_points, m.tris, m.n_tris, NULL), SMESH_OK);
    c.s = &s;
    ref = (double *)malloc(3 * s.n * sizeof *ref);
    for (i = 0; i < 3 * s.n; ++i) ref[i] = (double)s.points[i];
    c.ref = ref;
    b[0].p = s.points; b[0].n = 3 * s.n * sizeof(smesh_real); b[0].inout = 0;
    b[1].p = s.nbr; b[1].n = 3 * s.n * sizeof(uint32_t); b[1].inout = 0;
    fa_run("smesh_simplex_to_trimesh", sm_to_tri, &c, b, 2);
    b[0].inout = 1;
    fa_run("smesh_evolve", sm_evolve, &c, b, 2);
    fa_run("smesh_refine_to_level", sm_refine, &c, b, 2);
    s.points[0] += 3;   /* a fold for the guard to work on */
    fa_run("smesh_unfold", sm_unfold, &c, b, 2);
    memcpy(mask, g_mask, sizeof mask);
    c.mask = mask;
    b[0].p = mask; b[0].n = sizeof mask; b[0].inout = 1;
    fa_run("smesh_components", sm_components, &c, b, 1);
    fa_run("smesh_fill_cavities", sm_fill, &c, b, 1);
    fa_run("smesh_morph", sm_morph, &c, b, 1);
    b[0].p = g_mask; b[0].inout = 0;
    fa_run("smesh_antialias", sm_antialias, &c, b, 1);
    fa_run("smesh_crop", sm_crop, &c, b, 1);
    fa_run("smesh_genus0_surface", sm_genus0, &c, b, 1);
    b[0].p = g_fmask; b[0].n = sizeof g_fmask;
    fa_run("smesh_resample", sm_resample, &c, b, 1);
    free(ref);
    smesh_simplex_free(&s);
    smesh_trimesh_free(&m);
}

/* ---- vfc.h ---- */
static vfc_real g_edge[GN * GN * GN], g_vx[GN * GN * GN], g_vy[GN * GN * GN], g_vz[GN * GN * GN];
static const size_t g_vdims[3] = {GN, GN, GN};
static int vf_fft(void *c, fa *st)
{
    vfc_allocator a; vfc_fft *f = NULL; int r; (void)c; FA_INIT(a, st);
    r = vfc_fft_create(&f, 12, 10, 9, &a);
    if (r == VFC_OK) vfc_fft_destroy(f);
    return r;
}
static int vf_ctx(void *c, fa *st)
{
    vfc_allocator a; vfc_ctx *x = NULL; double sp[3] = {1, 1.2, 0.9}; vfc_params p; int r; (void)c; FA_INIT(a, st);
    memset(&p, 0, sizeof p); p.radius = 4;
    r = vfc_ctx_create(&x, g_vdims, sp, &p, VFC_CTX_FIELD | VFC_CTX_POTENTIAL, &a);
    if (r == VFC_OK) vfc_ctx_destroy(x);
    return r;
}
static int vf_edge(void *c, fa *st)
{
    vfc_allocator a; double sp[3] = {1, 1.2, 0.9}; (void)c; FA_INIT(a, st);
    return vfc_edge_map(g_edge, (const vfc_real *)c, g_vdims, sp, 1.0, &a);
}
static int vf_gvf(void *c, fa *st)
{
    vfc_allocator a; double sp[3] = {1, 1.2, 0.9}; FA_INIT(a, st);
    return vfc_gvf(g_vx, g_vy, g_vz, (const vfc_real *)c, g_vdims, sp, 0.2, 3, &a);
}
static void test_faults_vfc(void **state)
{
    static vfc_real img[GN * GN * GN]; size_t i; buf b;
    (void)state;
    for (i = 0; i < GN * GN * GN; ++i) img[i] = (vfc_real)g_mask[i];
    b.p = img; b.n = sizeof img; b.inout = 0;
    fa_run("vfc_fft_create", vf_fft, NULL, &b, 0);
    fa_run("vfc_ctx_create", vf_ctx, NULL, &b, 0);
    fa_run("vfc_edge_map", vf_edge, img, &b, 1);
    fa_run("vfc_gvf", vf_gvf, img, &b, 1);
}

/* ---- gmm_reg.h ---- */
static double quad_fn(void *u, const double *x, double *g, size_t n)
{
    size_t i; double f = 0; (void)u;
    for (i = 0; i < n; ++i) { double d = x[i] - (double)i; f += d * d; g[i] = 2 * d; }
    return f;
}
static int gm_kd(void *c, fa *st)
{
    gmmreg_allocator a; gmmreg_kdtree t; int r; (void)c; FA_INIT(a, st);
    r = gmmreg_kdtree_build(&t, g_v, NV, 3, &a);
    if (r == GMMREG_OK) gmmreg_kdtree_free(&t);
    return r;
}
static int gm_bvh(void *c, fa *st)
{
    gmmreg_allocator a; gmmreg_mesh_bvh b; int r; (void)c; FA_INIT(a, st);
    r = gmmreg_mesh_bvh_build(&b, g_v, NV, g_t, NT, &a);
    if (r == GMMREG_OK) gmmreg_mesh_bvh_free(&b);
    return r;
}
static int gm_lbfgs(void *c, fa *st)
{
    gmmreg_allocator a; double *x = (double *)c; FA_INIT(a, st);
    return gmmreg_lbfgs(x, 6, quad_fn, NULL, NULL, NULL, &a);
}
static int gm_icp(void *c, fa *st)
{
    gmmreg_allocator a; double T[16]; (void)c; FA_INIT(a, st);
    return gmmreg_icp(T, g_v2, NV, g_v, NV, NULL, NULL, NULL, &a);
}
static int gm_gmm(void *c, fa *st)
{
    gmmreg_allocator a; double T[16]; gmmreg_gmm_params p; (void)c; FA_INIT(a, st);
    memset(&p, 0, sizeof p); p.model = GMMREG_AFFINE; p.dim = 3; p.max_iter = 5;
    return gmmreg_gmm(T, g_v2, NV, g_v, NV, &p, NULL, &a);
}
static int gm_obj(void *c, fa *st)
{
    gmmreg_allocator a; double T[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}, f; gmmreg_gmm_params p; (void)c;
    FA_INIT(a, st);
    memset(&p, 0, sizeof p); p.model = GMMREG_AFFINE; p.dim = 3;
    return gmmreg_gmm_objective(&f, T, 0.3, g_v2, NV, g_v, NV, &p, &a);
}
static int gm_nicp(void *c, fa *st)
{
    gmmreg_allocator a; static double out[3 * NV]; gmmreg_nicp_params p; double al[2] = {5, 1}; (void)c; FA_INIT(a, st);
    memset(&p, 0, sizeof p); p.alphas = al; p.nalphas = 2; p.max_inner = 1; p.cg_max_iter = 20;
    return gmmreg_nicp(out, g_v, NV, g_t, NT, g_v2, NV, g_t, NT, &p, NULL, &a);
}
static int gm_place(void *c, fa *st)
{
    gmmreg_allocator a; double T[16]; gmmreg_place_params p; double sc[1] = {0.3}; (void)c; FA_INIT(a, st);
    memset(&p, 0, sizeof p); p.screen_points = 60; p.points = 100; p.scales = sc; p.nscales = 1;
    return gmmreg_place(T, g_v2, NV, g_v, NV, &p, NULL, &a);
}
static int gm_grid(void *c, fa *st)
{
    gmmreg_allocator a; size_t idx[NV], cnt; (void)c; FA_INIT(a, st);
    return gmmreg_grid_subsample(idx, &cnt, g_v, NV, 50, &a);
}
static double g_h[NV];   /* a per-vertex scalar standing in for curvature */
static int gm_turn(void *c, fa *st)
{
    gmmreg_allocator a; double T[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}; gmmreg_turn_params p; (void)c;
    FA_INIT(a, st);
    memset(&p, 0, sizeof p); p.range_deg = 4;
    return gmmreg_turn_search(T, g_v2, g_h, NV, g_v, g_h, NV, g_t, NT, &p, NULL, &a);
}
static void test_faults_gmm_reg(void **state)
{
    buf b[3]; double x[6] = {0};
    (void)state;
    b[0].p = g_v; b[0].n = sizeof g_v; b[0].inout = 0;
    b[1].p = g_v2; b[1].n = sizeof g_v2; b[1].inout = 0;
    b[2].p = g_t; b[2].n = sizeof g_t; b[2].inout = 0;
    fa_run("gmmreg_kdtree_build", gm_kd, NULL, b, 1);
    fa_run("gmmreg_mesh_bvh_build", gm_bvh, NULL, b, 3);
    fa_run("gmmreg_icp", gm_icp, NULL, b, 2);
    fa_run("gmmreg_gmm", gm_gmm, NULL, b, 2);
    fa_run("gmmreg_gmm_objective", gm_obj, NULL, b, 2);
    fa_run("gmmreg_nicp", gm_nicp, NULL, b, 3);
    fa_run("gmmreg_place", gm_place, NULL, b, 2);
    fa_run("gmmreg_grid_subsample", gm_grid, NULL, b, 1);
    { size_t i; for (i = 0; i < NV; ++i) g_h[i] = g_v[3 * i + 2]; }
    fa_run("gmmreg_turn_search", gm_turn, NULL, b, 3);
    b[0].p = x; b[0].n = sizeof x; b[0].inout = 1;
    fa_run("gmmreg_lbfgs", gm_lbfgs, x, b, 1);
}

/* ---- ssm_pca.h ---- */
#define SK 6
#define SN 40
static ssm_real g_shapes[SK * 3 * SN];
static int ss_gpa(void *c, fa *st)
{
    ssm_allocator a; static ssm_real al[SK * 3 * SN], mean[3 * SN]; (void)c; FA_INIT(a, st);
    return ssm_gpa(al, mean, NULL, NULL, g_shapes, SK, SN, NULL, &a);
}
static int ss_fit(void *c, fa *st)
{
    ssm_allocator a; ssm_model m; int r; (void)c; FA_INIT(a, st);
    r = ssm_model_fit(&m, NULL, NULL, g_shapes, SK, SN, NULL, &a);
    if (r == SSM_OK) ssm_model_free(&m);
    return r;
}
static int ss_project(void *c, fa *st)
{
    ssm_allocator a; ssm_real b[SK]; const ssm_model *m = (const ssm_model *)c; FA_INIT(a, st);
    return ssm_project(m, b, m->n_modes, NULL, g_shapes + 3 * SN, NULL, &a);
}
static int ss_load(void *c, fa *st)
{
    ssm_allocator a; ssm_model m; buf *b = (buf *)c; int r; FA_INIT(a, st);
    r = ssm_model_load_mem(&m, b->p, b->n, &a);
    if (r == SSM_OK) ssm_model_free(&m);
    return r;
}
static int ss_eval(void *c, fa *st)
{
    ssm_allocator a; ssm_eval_params p; ssm_eval_result er; double g[2], s[2]; size_t modes[2] = {1, 2}; (void)c;
    FA_INIT(a, st);
    memset(&p, 0, sizeof p); memset(&er, 0, sizeof er);
    p.n_samples = 20; er.gen_mm = g; er.spec_mm = s;
    return ssm_evaluate(&er, g_shapes, SK, SN, modes, 2, &p, &a);
}
static int ss_pcafem(void *c, fa *st)
{
    ssm_allocator a; ssm_model m; ssm_pcafem_params p; int r; (void)c; FA_INIT(a, st);
    memset(&p, 0, sizeof p); p.n_vib = 2; p.n_landmarks = 20;
    r = ssm_model_fit_pcafem(&m, g_shapes, SK, SN, &p, &a);
    if (r == SSM_OK) ssm_model_free(&m);
    return r;
}
static int ss_covedit(void *c, fa *st)
{
    ssm_allocator a; ssm_model m; ssm_covedit_params p; int r; (void)c; FA_INIT(a, st);
    memset(&p, 0, sizeof p); p.rank = 4; p.n_landmarks = 20;
    r = ssm_model_fit_covedit(&m, g_shapes, SK, SN, &p, &a);
    if (r == SSM_OK) ssm_model_free(&m);
    return r;
}
static int ss_load_file(void *c, fa *st)
{
    ssm_allocator a; ssm_model m; int r; FA_INIT(a, st);
    r = ssm_model_load_file(&m, (const char *)c, &a);
    if (r == SSM_OK) ssm_model_free(&m);
    return r;
}
static size_t g_idx[SN];
static int ss_fit_points(void *c, fa *st)
{
    ssm_allocator a; const ssm_model *m = (const ssm_model *)c; ssm_real b[SK]; ssm_transform T; FA_INIT(a, st);
    return ssm_fit_points(m, b, &T, NULL, NULL, g_idx, g_shapes + 2 * 3 * SN, NULL, SN, NULL, &a);
}
static int ss_ppca(void *c, fa *st)
{
    ssm_allocator a; const ssm_model *m = (const ssm_model *)c; double ll; FA_INIT(a, st);
    return ssm_ppca_log_likelihood(m, &ll, NULL, g_shapes + 3 * SN, m->n_modes, 0.01, NULL, &a);
}
static int ss_posterior(void *c, fa *st)
{
    ssm_allocator a; const ssm_model *m = (const ssm_model *)c; ssm_model post; ssm_posterior_params p; int r;
    FA_INIT(a, st);
    memset(&p, 0, sizeof p); p.sd = 0.1;
    r = ssm_posterior(m, &post, NULL, g_idx, g_shapes + 3 * SN, NULL, SN / 2, &p, &a);
    if (r == SSM_OK) ssm_model_free(&post);
    return r;
}
/* Gaussian-process models: a Gaussian kernel term alone on g_shapes' first shape, and a
   multi-scale kernel added to the PCA model c (ref NULL: the PCA mean) */
static int ss_gp(void *c, fa *st)
{
    ssm_allocator a; ssm_model out; ssm_kernel k; ssm_gp_params p; int r; FA_INIT(a, st);
    memset(&k, 0, sizeof k); memset(&p, 0, sizeof p);
    k.type = SSM_KERNEL_GAUSSIAN; k.scale = 4; k.sigma = 20;
    p.rank = 6; p.n_landmarks = 12; p.seed = 3;
    if (c) { k.type = SSM_KERNEL_MULTISCALE; k.levels = 2; }
    r = ssm_gp_model(&out, c ? NULL : g_shapes, SN, &k, 1, (const ssm_model *)c, &p, &a);
    if (r == SSM_OK) ssm_model_free(&out);
    return r;
}
static void test_faults_ssm_pca(void **state)
{
    size_t k, i; uint64_t seed = 5; ssm_model m; buf b[2]; void *sv; size_t n, w; const char *path = tu_tmp_path("faults.ssm");
    (void)state;
    for (k = 0; k < SK; ++k)
        for (i = 0; i < 3 * SN; ++i)
            g_shapes[k * 3 * SN + i] = (ssm_real)(g_v[(i * 4) % (3 * NV)] * (1.0 + 0.05 * (double)k) + 0.1 * tu_rng_normal(&seed));
    b[0].p = g_shapes; b[0].n = sizeof g_shapes; b[0].inout = 0;
    fa_run("ssm_gpa", ss_gpa, NULL, b, 1);
    fa_run("ssm_model_fit", ss_fit, NULL, b, 1);
    fa_run("ssm_evaluate", ss_eval, NULL, b, 1);
    fa_run("ssm_model_fit_pcafem", ss_pcafem, NULL, b, 1);
    fa_run("ssm_model_fit_covedit", ss_covedit, NULL, b, 1);
    assert_int_equal(ssm_model_fit(&m, NULL, NULL, g_shapes, SK, SN, NULL, NULL), SSM_OK);
    b[1].p = m.modes; b[1].n = m.n_modes * 3 * SN * sizeof(ssm_real); b[1].inout = 0;
    fa_run("ssm_project", ss_project, &m, b, 2);
    for (i = 0; i < SN; ++i) g_idx[i] = i;
    fa_run("ssm_fit_points", ss_fit_points, &m, b, 2);
    fa_run("ssm_ppca_log_likelihood", ss_ppca, &m, b, 2);
    fa_run("ssm_posterior", ss_posterior, &m, b, 2);
    fa_run("ssm_gp_model", ss_gp, NULL, b, 1);
    {   /* with a PCA term: its mean, modes and variances unchanged too */
        buf g[3];
        g[0] = b[1];
        g[1].p = m.mean; g[1].n = 3 * SN * sizeof(ssm_real); g[1].inout = 0;
        g[2].p = m.variances; g[2].n = m.n_modes * sizeof(m.variances[0]); g[2].inout = 0;
        fa_run("ssm_gp_model (kernel + PCA)", ss_gp, &m, g, 3);
    }
    n = ssm_model_save_size(&m); sv = malloc(n);
    assert_int_equal(ssm_model_save_mem(&m, sv, n, &w), SSM_OK);
    b[0].p = sv; b[0].n = n;
    fa_run("ssm_model_load_mem", ss_load, b, b, 1);
    assert_int_equal(ssm_model_save_file(&m, path), SSM_OK);
    fa_run("ssm_model_load_file", ss_load_file, (void *)path, b, 1);
    remove(path);
    free(sv);
    ssm_model_free(&m);
}

/* ---- sph_demons.h ---- */
typedef struct sp_ctx { sphd_real S[3 * NV], A[3 * NV]; sphd_surface fs, ms; } sp_ctx;
static int sp_topo(void *c, fa *st)
{
    sphd_allocator a; sphd_topology t; (void)c; FA_INIT(a, st);
    return sphd_mesh_topology(&t, g_v, NV, g_t, NT, &a);
}
static int sp_ico(void *c, fa *st)
{
    sphd_allocator a; sphd_mesh m; int r; (void)c; FA_INIT(a, st);
    r = sphd_icosphere(&m, 2, &a);
    if (r == SPHD_OK) sphd_mesh_free(&m);
    return r;
}
static int sp_qem(void *c, fa *st)
{
    sphd_allocator a; sphd_mesh m; sphd_qem_params p; uint32_t lk[2] = {0, 50}; int r; (void)c; FA_INIT(a, st);
    memset(&p, 0, sizeof p); p.target_vertices = 60;
    r = sphd_qem_simplify(&m, NULL, g_v, NV, g_t, NT, lk, 2, &p, &a);
    if (r == SPHD_OK) sphd_mesh_free(&m);
    return r;
}
static int sp_map(void *c, fa *st)
{
    sphd_allocator a; static sphd_real S[3 * NV]; (void)c; FA_INIT(a, st);
    return sphd_conformal_map(S, NULL, g_v, NV, g_t, NT, NULL, &a);
}
static int sp_loc(void *c, fa *st)
{
    sphd_allocator a; sphd_locator *L = NULL; sp_ctx *x = (sp_ctx *)c; int r; FA_INIT(a, st);
    r = sphd_locator_create(&L, x->S, NV, g_t, NT, &a);
    if (r == SPHD_OK) sphd_locator_destroy(L);
    return r;
}
static int sp_curv(void *c, fa *st)
{
    sphd_allocator a; static sphd_real H[NV]; (void)c; FA_INIT(a, st);
    return sphd_mean_curvature(H, g_v, NV, g_t, NT, 2, &a);
}
static sphd_demons_params small_demons(void)
{
    sphd_demons_params p; memset(&p, 0, sizeof p);
    p.nlevels = 1; p.levels[0] = 2; p.iters[0] = 2; p.rot_range_deg = -1;
    return p;
}
static int sp_demons(void *c, fa *st)
{
    sphd_allocator a; sp_ctx *x = (sp_ctx *)c; sphd_warp *w = NULL; sphd_demons_params p = small_demons(); int r;
    FA_INIT(a, st);
    r = sphd_demons(&w, NULL, &x->fs, &x->ms, &p, &a);
    if (r == SPHD_OK) sphd_warp_destroy(w);
    return r;
}
static int sp_transfer(void *c, fa *st)
{
    sphd_allocator a; sp_ctx *x = (sp_ctx *)c; sphd_demons_params p = small_demons(); uint32_t ids[3] = {1, 40, 90}, tri[3];
    sphd_real pts[9], bary[9]; FA_INIT(a, st);
    return sphd_transfer(pts, tri, bary, NULL, &x->fs, ids, 3, &x->ms, &p, &a);
}
static int sp_transfer_maps(void *c, fa *st)   /* both sphere maps computed inside: one block each */
{
    sphd_allocator a; sp_ctx *x = (sp_ctx *)c; sphd_demons_params p = small_demons(); uint32_t ids[3] = {1, 40, 90};
    sphd_surface fs = x->fs, ms = x->ms; sphd_real pts[9]; FA_INIT(a, st);
    fs.sphere = NULL; ms.sphere = NULL;
    return sphd_transfer(pts, NULL, NULL, NULL, &fs, ids, 3, &ms, &p, &a);
}
static int sp_area(void *c, fa *st)
{
    sphd_allocator a; sp_ctx *x = (sp_ctx *)c; sphd_area_params p; FA_INIT(a, st);
    memset(&p, 0, sizeof p); p.max_iter = 3;
    return sphd_area_correct(x->A, NULL, g_v, NV, g_t, NT, &p, &a);   /* A: the conformal map, in place */
}
static int sp_shfit(void *c, fa *st)
{
    sphd_allocator a; sp_ctx *x = (sp_ctx *)c; static sphd_real coef[3 * 16]; sphd_sh_params p; FA_INIT(a, st);
    memset(&p, 0, sizeof p); p.degree = 3;
    return sphd_sh_fit(coef, NULL, g_v, x->S, NV, g_t, NT, &p, &a);
}
static int sp_spharm(void *c, fa *st)
{
    sphd_allocator a; static sphd_real pts[3 * 162]; sphd_spharm_params p; (void)c; FA_INIT(a, st);
    memset(&p, 0, sizeof p); p.degree = 3; p.level = 2;
    return sphd_spharm(pts, NULL, g_v, NV, g_t, NT, &p, &a);
}
static int sp_landmarks(void *c, fa *st)
{
    sphd_allocator a; uint32_t ids[6]; size_t n = 0; (void)c; FA_INIT(a, st);
    return sphd_curvature_landmarks(ids, &n, g_v, NV, g_t, NT, 6, &a);
}
static int sp_farthest(void *c, fa *st)
{
    sphd_allocator a; uint32_t ids[30], seeds[2] = {3, 77}; (void)c; FA_INIT(a, st);
    return sphd_farthest_points(ids, g_v, NV, seeds, 2, 30, &a);
}
static int sp_delaunay(void *c, fa *st)
{
    sphd_allocator a; sp_ctx *x = (sp_ctx *)c; static uint32_t tris[3 * (2 * NV - 4)]; size_t nt = 0; FA_INIT(a, st);
    return sphd_sphere_delaunay(tris, &nt, x->S, NV, &a);   /* the conformal map: NV points on the unit sphere */
}
static void test_faults_sph_demons(void **state)
{
    static sp_ctx c; buf b[3];
    (void)state;
    b[0].p = g_v; b[0].n = sizeof g_v; b[0].inout = 0;
    b[1].p = g_t; b[1].n = sizeof g_t; b[1].inout = 0;
    assert_int_equal(sphd_conformal_map(c.S, NULL, g_v, NV, g_t, NT, NULL, NULL), SPHD_OK);
    b[2].p = c.S; b[2].n = sizeof c.S; b[2].inout = 0;
    c.fs.verts = g_v; c.fs.sphere = c.S; c.fs.nv = NV; c.fs.tris = g_t; c.fs.nt = NT; c.fs.feature = NULL;
    c.ms = c.fs; c.ms.verts = g_v2;
    fa_run("sphd_mesh_topology", sp_topo, &c, b, 2);
    fa_run("sphd_icosphere", sp_ico, &c, b, 0);
    fa_run("sphd_qem_simplify", sp_qem, &c, b, 2);
    fa_run("sphd_conformal_map", sp_map, &c, b, 2);
    fa_run("sphd_locator_create", sp_loc, &c, b, 3);
    fa_run("sphd_mean_curvature", sp_curv, &c, b, 2);
    fa_run("sphd_demons", sp_demons, &c, b, 3);
    fa_run("sphd_transfer", sp_transfer, &c, b, 3);
    fa_run("sphd_transfer (maps)", sp_transfer_maps, &c, b, 2);
    memcpy(c.A, c.S, sizeof c.S);
    {
        buf ab[3]; ab[0] = b[0]; ab[1] = b[1]; ab[2].p = c.A; ab[2].n = sizeof c.A; ab[2].inout = 1;
        fa_run("sphd_area_correct", sp_area, &c, ab, 3);
    }
    fa_run("sphd_sh_fit", sp_shfit, &c, b, 3);
    fa_run("sphd_spharm", sp_spharm, &c, b, 2);
    fa_run("sphd_curvature_landmarks", sp_landmarks, &c, b, 2);
    fa_run("sphd_farthest_points", sp_farthest, &c, b, 1);
    fa_run("sphd_sphere_delaunay", sp_delaunay, &c, b + 2, 1);
}

/* ---- ccbd.h ---- */
typedef struct cb_ctx { ccbd_model m; ccbd_real out[2 * 3 * NV]; } cb_ctx;
static ccbd_model_params cb_params(void) { ccbd_model_params p; memset(&p, 0, sizeof p); p.n_handles = 6; p.admm_max_iter = 20; return p; }
static int cb_create(void *c, fa *st)
{
    ccbd_allocator a; ccbd_model m; ccbd_model_params p = cb_params(); int r; (void)c; FA_INIT(a, st);
    r = ccbd_model_create(&m, g_v, NV, g_t, NT, &p, &a);
    if (r == CCBD_OK || r == CCBD_ERR_NOCONVERGE) { ccbd_model_free(&m); r = CCBD_OK; }
    return r;
}
static int cb_check(void *c, fa *st)
{
    ccbd_allocator a; cb_ctx *x = (cb_ctx *)c; int why; FA_INIT(a, st);
    return ccbd_check(&x->m, &why, g_v2, NULL, NULL, &a);
}
static int cb_gen(void *c, fa *st)
{
    ccbd_allocator a; cb_ctx *x = (cb_ctx *)c; ccbd_gen_params g; int r; FA_INIT(a, st);
    memset(&g, 0, sizeof g); g.seed = 3;
    r = ccbd_generate(&x->m, x->out, 2, NULL, NULL, NULL, 0, &g, NULL, &a);
    return r == CCBD_ERR_NOCONVERGE ? CCBD_OK : r;
}
static int cb_nrm(void *c, fa *st)
{
    ccbd_allocator a; cb_ctx *x = (cb_ctx *)c; ccbd_gen_params g; int r; FA_INIT(a, st);
    memset(&g, 0, sizeof g); g.seed = 3;
    r = ccbd_nrm_generate(&x->m, x->out, 2, NULL, NULL, NULL, 0, &g, NULL, &a);
    return r == CCBD_ERR_NOCONVERGE ? CCBD_OK : r;
}
static int cb_augment(void *c, fa *st)
{
    ccbd_allocator a; cb_ctx *x = (cb_ctx *)c; ccbd_augment_params p; int r; FA_INIT(a, st);
    memset(&p, 0, sizeof p); p.model = cb_params(); p.gen.seed = 4;
    r = ccbd_augment(x->out, 2, NULL, NULL, g_v, NV, g_t, NT, g_v2, 1, &p, &a);
    return r == CCBD_ERR_NOCONVERGE ? CCBD_OK : r;
}
static void test_faults_ccbd(void **state)
{
    static cb_ctx c; buf b[3]; ccbd_model_params p = cb_params(); int r;
    (void)state;
    b[0].p = g_v; b[0].n = sizeof g_v; b[0].inout = 0;
    b[1].p = g_t; b[1].n = sizeof g_t; b[1].inout = 0;
    b[2].p = g_v2; b[2].n = sizeof g_v2; b[2].inout = 0;
    fa_run("ccbd_model_create", cb_create, &c, b, 2);
    r = ccbd_model_create(&c.m, g_v, NV, g_t, NT, &p, NULL);
    assert_true(r == CCBD_OK || r == CCBD_ERR_NOCONVERGE);
    fa_run("ccbd_check", cb_check, &c, b, 3);
    fa_run("ccbd_generate", cb_gen, &c, b, 3);
    fa_run("ccbd_nrm_generate", cb_nrm, &c, b, 3);
    fa_run("ccbd_augment", cb_augment, &c, b, 3);
    ccbd_model_free(&c.m);
}

/* ---- synth.h (SYNTH_MALLOC -> tu_malloc: the test_util shim, cmocka counts the leaks) ---- */
static void test_faults_synth(void **state)
{
    synth_population_params p; synth_subject s; synth_surface su; long k; int r;
    (void)state;
    memset(&p, 0, sizeof p); p.kind = SYNTH_BEAN; p.target_vertices = 162; p.count = 2;
    for (k = 0;; ++k) {
        tu_fail_after(k);
        r = synth_subject_generate(&p, 1, 1, &s);
        tu_fail_off();
        if (k >= tu_alloc_count) { assert_int_equal(r, SYNTH_OK); break; }
        assert_int_equal(r, SYNTH_ERR_NOMEM);
    }
    for (k = 0;; ++k) {
        tu_fail_after(k);
        r = synth_surface_init(&su, s.verts, s.nv, s.tris, s.nt);
        tu_fail_off();
        if (k >= tu_alloc_count) { assert_int_equal(r, SYNTH_OK); synth_surface_free(&su); break; }
        assert_int_equal(r, SYNTH_ERR_NOMEM);
    }
    synth_subject_free(&s);
}

/* ================================================================== 3. fuzz findings */
/* fuzz_simplex_mesh: a spacing whose square underflows to 0 made the distance transform's
   envelope step below index 0 (UBSan: pointer overflow); any result code is fine, no UB. */
static void test_fuzz_edt_tiny_spacing(void **state)
{
    uint8_t mask[GN * GN * GN]; size_t d[3] = {GN, GN, GN}, i; double sp[3] = {1.25, 1.25, 1e-200}; int r;
    float *f = NULL; smesh_aa_params ap;
    (void)state;
    memcpy(mask, g_mask, sizeof mask);
    r = smesh_morph(mask, d, sp, SMESH_CLOSE, 1.0, NULL);
    assert_true(r == SMESH_OK || r == SMESH_ERR_ARG);
    for (i = 0; i < sizeof mask; ++i) assert_true(mask[i] <= 1);
    memset(&ap, 0, sizeof ap); ap.method = SMESH_AA_SDF;
    r = smesh_antialias(&f, g_mask, d, sp, &ap, NULL);
    if (r == SMESH_OK) smesh_free(f);
}

/* valgrind (make valgrind): ccbd.h's cage read its radii, edge lengths and counts from
   uninitialised allocations. An allocator that hands out 0xFF-filled blocks (NaN doubles) makes
   that visible without valgrind: every mean cage-edge length must come out finite and > 0. */
static void *dirty_alloc(size_t n, void *u) { void *p = _test_malloc(n, __FILE__, __LINE__); (void)u; if (p) memset(p, 0xFF, n); return p; }
static void dirty_free(void *p, void *u) { (void)u; _test_free(p, __FILE__, __LINE__); }
static void test_valgrind_ccbd_uninit(void **state)
{
    ccbd_allocator a; ccbd_model m; ccbd_model_params p = cb_params(); size_t j; int r;
    (void)state;
    a.alloc = dirty_alloc; a.free = dirty_free; a.user = NULL;
    r = ccbd_model_create(&m, g_v, NV, g_t, NT, &p, &a);
    assert_true(r == CCBD_OK || r == CCBD_ERR_NOCONVERGE);
    for (j = 0; j < m.n_handles; ++j) assert_true(isfinite(m.edge_len[j]) && m.edge_len[j] > 0);
    ccbd_model_free(&m);
}

static int group_setup(void **state) { (void)state; setup_inputs(); return 0; }

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_truncated_meshes),
        cmocka_unit_test(test_truncated_volumes),
        cmocka_unit_test(test_truncated_inflate),
        cmocka_unit_test(test_faults_shape_io),
        cmocka_unit_test(test_faults_simplex_mesh),
        cmocka_unit_test(test_faults_vfc),
        cmocka_unit_test(test_faults_gmm_reg),
        cmocka_unit_test(test_faults_ssm_pca),
        cmocka_unit_test(test_faults_sph_demons),
        cmocka_unit_test(test_faults_ccbd),
        cmocka_unit_test(test_faults_synth),
        cmocka_unit_test(test_fuzz_edt_tiny_spacing),
        cmocka_unit_test(test_valgrind_ccbd_uninit),
    };
    return cmocka_run_group_tests(tests, group_setup, NULL);
}
