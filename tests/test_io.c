/* Tests for examples/shape_io.h: mesh and volume formats. */
#include "test_util.h"

#define SHAPE_IO_MALLOC(n, u) ((void)(u), tu_malloc(n))
#define SHAPE_IO_FREE(p, u) ((void)(u), test_free(p))
#define SHAPE_IO_IMPLEMENTATION
#include "shape_io.h"

static const sio_format all_fmts[] = {SIO_VTK, SIO_VTK_ASCII, SIO_PLY, SIO_PLY_ASCII, SIO_STL, SIO_STL_ASCII, SIO_OBJ, SIO_OFF};
static const char *const fmt_names[] = {"auto", "vtk", "vtk-ascii", "ply", "ply-ascii", "stl", "stl-ascii", "obj", "off"};
#define NFMT (sizeof all_fmts / sizeof all_fmts[0])

/* Random mesh where every vertex is used and positions are distinct (so STL welding restores
   the same vertex set). */
static void make_mesh(sio_mesh *m, size_t nv, size_t nt, uint64_t seed, int with_scalars)
{
    size_t i;
    memset(m, 0, sizeof *m);
    m->nv = nv; m->nt = nt;
    m->v = (sio_real *)malloc(3 * nv * sizeof(sio_real));
    m->t = (uint32_t *)malloc(3 * nt * sizeof(uint32_t));
    for (i = 0; i < 3 * nv; i++) m->v[i] = (sio_real)(tu_rng_uniform(&seed) * 200.0 - 100.0);
    for (i = 0; i < nt; i++) {
        uint32_t a, b, c;
        if (3 * i + 2 < nv) { a = (uint32_t)(3 * i); b = a + 1; c = a + 2; }
        else {
            a = (uint32_t)(tu_rng_next(&seed) % nv);
            do b = (uint32_t)(tu_rng_next(&seed) % nv); while (b == a);
            do c = (uint32_t)(tu_rng_next(&seed) % nv); while (c == a || c == b);
        }
        m->t[3 * i] = a; m->t[3 * i + 1] = b; m->t[3 * i + 2] = c;
    }
    if (with_scalars) {
        m->scalars = (sio_real *)malloc(nv * sizeof(sio_real));
        for (i = 0; i < nv; i++) m->scalars[i] = (sio_real)tu_rng_normal(&seed);
        strcpy(m->scalars_name, "thickness");
    }
}
static void free_plain(sio_mesh *m) { free(m->v); free(m->t); free(m->scalars); memset(m, 0, sizeof *m); }

static int is_float_fmt(sio_format f) { return f == SIO_PLY || f == SIO_PLY_ASCII || f == SIO_STL; }

/* read back must equal the original: same triangles (per corner position for STL) */
static void check_same(const sio_mesh *a, const sio_mesh *b, sio_format f)
{
    double tol = is_float_fmt(f) ? 1e-5 : 0.0;   /* |x| <= 100: float keeps ~6e-6 */
    size_t i; int c, j;
    assert_int_equal(a->nt, b->nt);
    assert_int_equal(a->nv, b->nv);
    if (f == SIO_STL || f == SIO_STL_ASCII) {
        for (i = 0; i < a->nt; i++) for (c = 0; c < 3; c++) for (j = 0; j < 3; j++)
            assert_near(a->v[3 * a->t[3 * i + c] + j], b->v[3 * b->t[3 * i + c] + j], tol);
    } else {
        for (i = 0; i < 3 * a->nt; i++) assert_int_equal(a->t[i], b->t[i]);
        for (i = 0; i < 3 * a->nv; i++) assert_near(a->v[i], b->v[i], tol);
    }
}

static void test_roundtrip_all(void **state)
{
    sio_mesh m; size_t k, r;
    (void)state;
    make_mesh(&m, 60, 90, 7, 1);
    for (k = 0; k < NFMT; k++) {
        void *buf; size_t n; sio_error err; sio_mesh back;
        assert_int_equal(sio_write_mesh_mem(&buf, &n, &m, all_fmts[k], &err), SIO_OK);
        for (r = 0; r < 2; r++) {   /* autodetected, then named */
            sio_result res = sio_read_mesh_mem(&back, buf, n, r ? all_fmts[k] : SIO_AUTO, &err);
            if (res) print_error("%s: %s\n", fmt_names[all_fmts[k]], err.msg);
            assert_int_equal(res, SIO_OK);
            check_same(&m, &back, all_fmts[k]);
            if (all_fmts[k] == SIO_VTK || all_fmts[k] == SIO_VTK_ASCII) {
                size_t i;
                assert_non_null(back.scalars);
                assert_string_equal(back.scalars_name, "thickness");
                for (i = 0; i < m.nv; i++) assert_near(back.scalars[i], m.scalars[i], 0.0);
            }
            sio_mesh_free(&back);
        }
        sio_free(buf);
    }
    free_plain(&m);
}

/* chains: write A, read, write B, read: the result equals the original for every pair */
static void test_roundtrip_pairs(void **state)
{
    sio_mesh m; size_t a, b;
    (void)state;
    make_mesh(&m, 25, 30, 21, 0);
    for (a = 0; a < NFMT; a++) for (b = 0; b < NFMT; b++) {
        void *buf; size_t n; sio_error err; sio_mesh mid, back;
        assert_int_equal(sio_write_mesh_mem(&buf, &n, &m, all_fmts[a], &err), SIO_OK);
        assert_int_equal(sio_read_mesh_mem(&mid, buf, n, SIO_AUTO, &err), SIO_OK);
        sio_free(buf);
        assert_int_equal(sio_write_mesh_mem(&buf, &n, &mid, all_fmts[b], &err), SIO_OK);
        assert_int_equal(sio_read_mesh_mem(&back, buf, n, SIO_AUTO, &err), SIO_OK);
        sio_free(buf);
        /* STL renumbers vertices in order of first use: compare per corner then */
        check_same(&m, &back, (is_float_fmt(all_fmts[a]) || is_float_fmt(all_fmts[b])) ? SIO_STL : SIO_STL_ASCII);
        sio_mesh_free(&mid); sio_mesh_free(&back);
    }
    free_plain(&m);
}

static void test_file_roundtrip_atomic(void **state)
{
    static const char *const ext[] = {".vtk", ".ply", ".stl", ".obj", ".off"};
    sio_mesh m, bad, back; size_t k; sio_error err; char path[256];
    (void)state;
    make_mesh(&m, 30, 40, 11, 0);
    for (k = 0; k < 5; k++) {
        snprintf(path, sizeof path, "%s%s", tu_tmp_path("test_io_tmp"), ext[k]);
        assert_int_equal(sio_write_mesh_file(path, &m, SIO_AUTO, &err), SIO_OK);
        assert_int_equal(sio_read_mesh_file(&back, path, &err), SIO_OK);
        check_same(&m, &back, sio_format_from_path(path));
        sio_mesh_free(&back);
        /* a failing write leaves the old file untouched */
        make_mesh(&bad, 30, 40, 12, 0);
        bad.t[5] = 999;
        assert_int_equal(sio_write_mesh_file(path, &bad, SIO_AUTO, &err), SIO_ERR_RANGE);
        assert_int_equal(sio_read_mesh_file(&back, path, &err), SIO_OK);
        check_same(&m, &back, sio_format_from_path(path));
        sio_mesh_free(&back);
        /* overwrite with another mesh replaces it */
        bad.t[5] = 1;
        assert_int_equal(sio_write_mesh_file(path, &bad, SIO_AUTO, &err), SIO_OK);
        assert_int_equal(sio_read_mesh_file(&back, path, &err), SIO_OK);
        check_same(&bad, &back, sio_format_from_path(path));
        sio_mesh_free(&back);
        free_plain(&bad);
        remove(path);
    }
    {   /* a double beyond float range cannot go to float formats (found by fuzzing) */
        void *buf; size_t n; sio_real keep = m.v[4];
        m.v[4] = (sio_real)-3.5e305;
        if (m.v[4] < -1e300 && m.v[4] - m.v[4] == 0) {   /* not when sio_real is float */
            assert_int_equal(sio_write_mesh_mem(&buf, &n, &m, SIO_PLY, &err), SIO_ERR_RANGE);
            assert_int_equal(sio_write_mesh_mem(&buf, &n, &m, SIO_PLY_ASCII, &err), SIO_ERR_RANGE);
            assert_int_equal(sio_write_mesh_mem(&buf, &n, &m, SIO_STL, &err), SIO_ERR_RANGE);
            assert_int_equal(sio_write_mesh_mem(&buf, &n, &m, SIO_VTK, &err), SIO_OK);
            assert_int_equal(sio_read_mesh_mem(&back, buf, n, SIO_VTK, &err), SIO_OK);
            assert_near(back.v[4], -3.5e305, 0);
            sio_mesh_free(&back); sio_free(buf);
        }
        m.v[4] = keep;
    }
    assert_int_equal(sio_write_mesh_file("build/no_such_dir/x.vtk", &m, SIO_AUTO, &err), SIO_ERR_IO);
    assert_int_equal(sio_write_mesh_file("build/x.unknown", &m, SIO_AUTO, &err), SIO_ERR_ARG);
    assert_int_equal(sio_read_mesh_file(&back, "build/does_not_exist.vtk", &err), SIO_ERR_IO);
    free_plain(&m);
}

static sio_mesh read_str(const char *s, sio_format f)
{
    sio_mesh m; sio_error err;
    sio_result r = sio_read_mesh_mem(&m, s, strlen(s), f, &err);
    if (r) print_error("unexpected: %s\n", err.msg);
    assert_int_equal(r, SIO_OK);
    return m;
}
static void check_tris(const sio_mesh *m, const uint32_t *t, size_t nt)
{
    size_t i;
    assert_int_equal(m->nt, nt);
    for (i = 0; i < 3 * nt; i++) assert_int_equal(m->t[i], t[i]);
}

static void test_ply_handwritten(void **state)
{
    const char *ply =
        "ply\r\nformat ascii 1.0\r\ncomment odd order and extras\r\n"
        "element vertex 4\r\nproperty float nx\r\nproperty double z\r\nproperty uchar red\r\nproperty float x\r\nproperty int y\r\n"
        "element material 2\r\nproperty list uchar float foo\r\nproperty int id\r\n"
        "element face 2\r\nproperty uchar flags\r\nproperty list uchar int vertex_indices\r\nproperty list uchar float texcoord\r\n"
        "end_header\r\n"
        "0.5 3 255 1 2\r\n0 6 1 4 5\r\n0 9 2 7 8\r\n0 12 3 10 11\r\n"
        "3 1 2 3 7\r\n0 8\r\n"
        "9 4 0 1 2 3 2 0.5 0.5\r\n1 3 0 2 1 0\r\n";
    static const uint32_t tris[] = {0, 1, 2, 0, 2, 3, 0, 2, 1};
    sio_mesh m; size_t i; unsigned char bin[1024]; size_t n = 0; sio_error err;
    (void)state;
    m = read_str(ply, SIO_AUTO);
    assert_int_equal(m.nv, 4);
    for (i = 0; i < 4; i++) { assert_near(m.v[3 * i], 1 + 3.0 * i, 0); assert_near(m.v[3 * i + 1], 2 + 3.0 * i, 0); assert_near(m.v[3 * i + 2], 3 + 3.0 * i, 0); }
    check_tris(&m, tris, 3);
    sio_mesh_free(&m);
    /* binary big endian, ushort list counts, uint indices, double y first */
    {
        const char *h = "ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty double y\nproperty short junk\nproperty float x\nproperty float z\n"
                        "element face 1\nproperty list ushort uint vertex_indices\nelement extra 1\nproperty list int short q\nend_header\n";
        const double ys[3] = {0.25, -1.5, 8};
        memcpy(bin, h, strlen(h)); n = strlen(h);
        for (i = 0; i < 3; i++) {
            uint64_t u; float fx = (float)(i + 0.5), fz = (float)(-1.0 * i); uint32_t w; int b;
            memcpy(&u, &ys[i], 8); for (b = 7; b >= 0; b--) bin[n++] = (unsigned char)(u >> (8 * b));
            bin[n++] = 0x12; bin[n++] = 0x34;
            memcpy(&w, &fx, 4); for (b = 3; b >= 0; b--) bin[n++] = (unsigned char)(w >> (8 * b));
            memcpy(&w, &fz, 4); for (b = 3; b >= 0; b--) bin[n++] = (unsigned char)(w >> (8 * b));
        }
        bin[n++] = 0; bin[n++] = 3;
        for (i = 0; i < 3; i++) { bin[n++] = 0; bin[n++] = 0; bin[n++] = 0; bin[n++] = (unsigned char)(2 - i); }
        bin[n++] = 0; bin[n++] = 0; bin[n++] = 0; bin[n++] = 2; bin[n++] = 1; bin[n++] = 2; bin[n++] = 3; bin[n++] = 4;
        assert_int_equal(sio_read_mesh_mem(&m, bin, n, SIO_AUTO, &err), SIO_OK);
        assert_int_equal(m.nv, 3); assert_int_equal(m.nt, 1);
        for (i = 0; i < 3; i++) { assert_near(m.v[3 * i], i + 0.5, 0); assert_near(m.v[3 * i + 1], ys[i], 0); assert_near(m.v[3 * i + 2], -1.0 * i, 0); }
        assert_int_equal(m.t[0], 2); assert_int_equal(m.t[1], 1); assert_int_equal(m.t[2], 0);
        sio_mesh_free(&m);
        /* every prefix of the binary file fails */
        for (i = 0; i < n; i++) assert_int_not_equal(sio_read_mesh_mem(&m, bin, i, SIO_PLY, &err), SIO_OK);
    }
}

static void test_obj_off_handwritten(void **state)
{
    const char *obj =
        "# comment\nmtllib x.mtl\no thing\nv 0 0 0\nv 1 0 0\nv 1 1 0 1.0\nv 0 1 0 0.5 0.5 0.5\nvt 0 0\nvn 0 0 1\n"
        "g grp\nusemtl m\ns off\nf 1/1/1 2/1/1 3/1/1 4/1/1\nf -4//1 -2//1 -1//1 # trailing comment\nf 2/1 3/1 1/1\nl 1 2\n";
    static const uint32_t tris[] = {0, 1, 2, 0, 2, 3, 0, 2, 3, 1, 2, 0};
    const char *off = "# header comment\nCOFF\n# counts\n5 2 0\n0 0 0 255 0 0 255\n1 0 0\n1 1 0\n\n0 1 0\n0.5 0.5 1 # apex\n"
                      "4 0 1 2 3 255 255 255\n3 0 1 4\n";
    static const uint32_t tris2[] = {0, 1, 2, 0, 2, 3, 0, 1, 4};
    sio_mesh m;
    (void)state;
    m = read_str(obj, SIO_AUTO);
    assert_int_equal(m.nv, 4);
    check_tris(&m, tris, 4);
    assert_near(m.v[7], 1, 0);
    sio_mesh_free(&m);
    m = read_str(off, SIO_AUTO);
    assert_int_equal(m.nv, 5);
    check_tris(&m, tris2, 3);
    assert_near(m.v[14], 1, 0);
    sio_mesh_free(&m);
    m = read_str("OFF 3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", SIO_OFF);
    assert_int_equal(m.nt, 1);
    sio_mesh_free(&m);
}

static void test_vtk_handwritten(void **state)
{
    const char *strip =
        "# vtk DataFile Version 2.0\nstrips and friends\nASCII\nDATASET POLYDATA\nPOINTS 6 float\n0 0 0 1 0 0 0 1 0\n1 1 0 0 2 0 1 2 0\n"
        "VERTICES 2 4\n1 0 1 5\nLINES 1 3\n2 0 1\nTRIANGLE_STRIPS 1 6\n5 0 1 2 3 4\nPOLYGONS 1 5\n4 2 3 5 4\n"
        "CELL_DATA 4\nSCALARS cellid int\nLOOKUP_TABLE default\n0 1 2 3\n"
        "POINT_DATA 6\nNORMALS n float\n0 0 1 0 0 1 0 0 1 0 0 1 0 0 1 0 0 1\nSCALARS rgb float 3\nLOOKUP_TABLE default\n"
        "1 2 3 1 2 3 1 2 3 1 2 3 1 2 3 1 2 3\nFIELD FieldData 2\nfoo 2 6 double\n1 2 3 4 5 6 7 8 9 10 11 12\nbar 1 6 int\n1 2 3 4 5 6\n"
        "COLOR_SCALARS c 2\n0 1 0 1 0 1 0 1 0 1 0 1\nTEXTURE_COORDINATES tc 2 float\n0 0 0 0 0 0 0 0 0 0 0 0\n"
        "SCALARS height double 1\nLOOKUP_TABLE default\n0 0.5 1 1.5 2 2.5\nLOOKUP_TABLE my 1\n0 0 0 1\n"
        "WEIRD_SECTION 3 x y z\n1 2 3\n";
    /* strip 0 1 2 3 4 -> (0 1 2) (2 1 3) (2 3 4); quad 2 3 5 4 -> (2 3 5) (2 5 4) */
    static const uint32_t tris[] = {0, 1, 2, 2, 1, 3, 2, 3, 4, 2, 3, 5, 2, 5, 4};
    const char *v51 =
        "# vtk DataFile Version 5.1\nvtk output\nASCII\nDATASET POLYDATA\nPOINTS 5 double\n0 0 0 1 0 0 1 1 0 0 1 0 0.5 0.5 1\n"
        "POLYGONS 3 7\nOFFSETS vtktypeint64\n0 3 7\nCONNECTIVITY vtktypeint64\n0 1 2 0 2 3 4\n"
        "METADATA\nINFORMATION 0\n\nPOINT_DATA 5\nSCALARS s float\n1 2 3 4 5\n";
    static const uint32_t tris51[] = {0, 1, 2, 0, 2, 3, 0, 3, 4};
    sio_mesh m; size_t i;
    (void)state;
    m = read_str(strip, SIO_AUTO);
    assert_int_equal(m.nv, 6);
    check_tris(&m, tris, 5);
    assert_non_null(m.scalars);
    assert_string_equal(m.scalars_name, "height");
    for (i = 0; i < 6; i++) assert_near(m.scalars[i], 0.5 * i, 0);
    sio_mesh_free(&m);
    m = read_str(v51, SIO_VTK);
    check_tris(&m, tris51, 3);
    assert_non_null(m.scalars);
    assert_near(m.scalars[4], 5, 0);
    sio_mesh_free(&m);
    /* binary 5.1 with int64 big-endian offsets, float points */
    {
        unsigned char b[512]; size_t n = 0; sio_error err; int k;
        const char *h = "# vtk DataFile Version 5.1\nx\nBINARY\nDATASET POLYDATA\nPOINTS 4 float\n";
        const float p[12] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
        const uint64_t off[2] = {0, 4}, con[4] = {0, 1, 2, 3};
        memcpy(b, h, strlen(h)); n = strlen(h);
        for (i = 0; i < 12; i++) { uint32_t u; memcpy(&u, &p[i], 4); for (k = 3; k >= 0; k--) b[n++] = (unsigned char)(u >> (8 * k)); }
        n += (size_t)sprintf((char *)b + n, "\nPOLYGONS 2 4\nOFFSETS vtktypeint64\n");
        for (i = 0; i < 2; i++) for (k = 7; k >= 0; k--) b[n++] = (unsigned char)(off[i] >> (8 * k));
        n += (size_t)sprintf((char *)b + n, "\nCONNECTIVITY vtktypeint64\n");
        for (i = 0; i < 4; i++) for (k = 7; k >= 0; k--) b[n++] = (unsigned char)(con[i] >> (8 * k));
        b[n++] = '\n';
        assert_int_equal(sio_read_mesh_mem(&m, b, n, SIO_AUTO, &err), SIO_OK);
        assert_int_equal(m.nt, 2);
        assert_int_equal(m.t[3], 0); assert_int_equal(m.t[4], 2); assert_int_equal(m.t[5], 3);
        assert_near(m.v[7], 1, 0);
        sio_mesh_free(&m);
    }
}

static void test_stl_welding(void **state)
{
    const char *ascii =
        "solid two\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 1 1 0\nendloop\nendfacet\n"
        "  facet normal 0 0 1\n outer loop\n  vertex -0 0 0\n  vertex 1 1 0\n vertex 0 1 0\n endloop\n endfacet\nendsolid two\n"
        "solid second\nfacet normal 0 0 0\nouter loop\nvertex 1 1 0\nvertex 0 1 0\nvertex 0 1 1e-30\nendloop\nendfacet\nendsolid\n";
    static const uint32_t tris[] = {0, 1, 2, 0, 2, 3, 2, 3, 4};
    unsigned char bin[84 + 50 * 3]; size_t i, j; sio_mesh m; sio_error err;
    static const float corners[3][9] = {{0, 0, 0, 2, 0, 0, 2, 2, 0}, {0, 0, 0, 2, 2, 0, 0, 2, 0}, {2, 2, 0, 0, 2, 0, 0, 2, 5}};
    (void)state;
    m = read_str(ascii, SIO_AUTO);
    assert_int_equal(m.nv, 5);
    check_tris(&m, tris, 3);
    sio_mesh_free(&m);
    memset(bin, 0, sizeof bin);
    memcpy(bin, "solid but actually binary", 25);   /* must not fool the detector */
    bin[80] = 3;
    for (i = 0; i < 3; i++) for (j = 0; j < 9; j++) memcpy(bin + 84 + 50 * i + 12 + 4 * j, &corners[i][j], 4);  /* little-endian host */
    assert_int_equal(sio_read_mesh_mem(&m, bin, sizeof bin, SIO_AUTO, &err), SIO_OK);
    assert_int_equal(m.nv, 5);
    check_tris(&m, tris, 3);
    assert_near(m.v[14], 5, 0);
    sio_mesh_free(&m);
}

/* ---- malformed inputs: code and position in the message */
typedef struct bad_case { const char *text; sio_format fmt; sio_result code; size_t line; } bad_case;
static void test_malformed(void **state)
{
    static const bad_case cases[] = {
        {"# vtk DataFile Version 3.0\nx\nASCII\nDATASET POLYDATA\nPOINTS 3 float\n0 0 0 1 0 0 0 1 x\n", SIO_VTK, SIO_ERR_MALFORMED, 6},
        {"# vtk DataFile Version 3.0\nx\nASCII\nDATASET POLYDATA\nPOINTS 3 float\n0 0 0 1 0 0 0 1\n", SIO_VTK, SIO_ERR_TRUNCATED, 6},
        {"# vtk DataFile Version 3.0\nx\nASCII\nDATASET POLYDATA\nPOINTS 3 float\n0 0 0 1 0 0 0 1 0\nPOLYGONS 1 4\n3 0 1 7\n", SIO_VTK, SIO_ERR_RANGE, 8},
        {"# vtk DataFile Version 3.0\nx\nASCII\nDATASET POLYDATA\nPOINTS 3 float\n0 0 0 1 0 0\nnan 1 0\n", SIO_VTK, SIO_ERR_NONFINITE, 5},
        {"# vtk DataFile Version 3.0\nx\nASCII\nDATASET POLYDATA\nPOINTS 1099511627776 float\n0 0 0\n", SIO_VTK, SIO_ERR_LIMIT, 5},
        {"# vtk DataFile Version 3.0\nx\nASCII\nDATASET POLYDATA\nPOINTS 100000 float\n0 0 0\n", SIO_VTK, SIO_ERR_TRUNCATED, 5},
        {"# vtk DataFile Version 3.0\nx\nASCII\nDATASET POLYDATA\nPOINTS 3 float\n0 0 0 1 0 0 0 1 0\nPOLYGONS 1 4\n5 0 1 2\n", SIO_VTK, SIO_ERR_MALFORMED, 7},
        {"# vtk DataFile Version 3.0\nx\nASCII\nDATASET STRUCTURED_POINTS\n", SIO_VTK, SIO_ERR_UNSUPPORTED, 4},
        {"# vtk DataFile Version 3.0\nx\nHEX\n", SIO_VTK, SIO_ERR_MALFORMED, 3},
        {"ply\nformat ascii 1.0\nelement vertex 1099511627776\nproperty float x\nproperty float y\nproperty float z\nend_header\n", SIO_PLY, SIO_ERR_LIMIT, 3},
        {"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n0 zero 0\n", SIO_PLY, SIO_ERR_MALFORMED, 9},
        {"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n0 1 0\n1 0 0\n3 0 1 3\n", SIO_PLY, SIO_ERR_RANGE, 13},
        {"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 inf 0\n", SIO_PLY, SIO_ERR_NONFINITE, 8},
        {"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n", SIO_PLY, SIO_ERR_TRUNCATED, 7},
        {"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty blob z\nend_header\n", SIO_PLY, SIO_ERR_MALFORMED, 6},
        {"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", SIO_OBJ, SIO_ERR_RANGE, 4},
        {"v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n", SIO_OBJ, SIO_ERR_RANGE, 4},
        {"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", SIO_OBJ, SIO_ERR_MALFORMED, 4},
        {"v 0 0 0\nv 1 x 0\n", SIO_OBJ, SIO_ERR_MALFORMED, 2},
        {"# c\nv 0 0 0\nv 1 0\n", SIO_OBJ, SIO_ERR_MALFORMED, 3},
        {"v 0 0 0\nv nan 0 0\n", SIO_OBJ, SIO_ERR_NONFINITE, 2},
        {"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n", SIO_OFF, SIO_ERR_RANGE, 6},
        {"OFF\n3 1 0\n0 0 0\n1 0 y\n0 1 0\n3 0 1 2\n", SIO_OFF, SIO_ERR_MALFORMED, 4},
        {"OFF\n1099511627776 1 0\n0 0 0\n", SIO_OFF, SIO_ERR_LIMIT, 2},
        {"OFF\n3000 1 0\n0 0 0\n", SIO_OFF, SIO_ERR_TRUNCATED, 2},
        {"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1\n", SIO_OFF, SIO_ERR_MALFORMED, 6},
        {"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 1 1 0\nendloop\nendfacet\nendsolid x\n", SIO_STL, SIO_OK, 0},
        {"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 1 1 0\nendloop\nendfacet\n", SIO_STL, SIO_ERR_TRUNCATED, 9},
        {"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 1 q 0\nendloop\nendfacet\nendsolid\n", SIO_STL, SIO_ERR_MALFORMED, 6},
        {"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 1 nan 0\nendloop\nendfacet\nendsolid\n", SIO_STL, SIO_ERR_NONFINITE, 6},
        {"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 1 1 0\nendloop\nfacet\nendsolid\n", SIO_STL, SIO_ERR_MALFORMED, 8},
        {"hello world\n", SIO_AUTO, SIO_ERR_FORMAT, 0},
        /* found by fuzzing: cells running out of entries, attributes before POINTS */
        {"# vtk DataFile Version 3.0\nx\nASCII\nDATASET POLYDATA\nPOINTS 3 float\n0 0 0 1 0 0 0 1 0\nPOLYGONS 2 4\n3 0 1 2\n", SIO_VTK, SIO_ERR_MALFORMED, 7},
        {"# vtk DataFile Version 3.0\nx\nASCII\nDATASET POLYDATA\nPOINT_DATA 0\nSCALARS s float\nPOINTS 1 float\n0 0 0\n", SIO_VTK, SIO_ERR_MALFORMED, 5},
    };
    size_t i;
    (void)state;
    for (i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        sio_mesh m; sio_error err; char want[32];
        sio_result r = sio_read_mesh_mem(&m, cases[i].text, strlen(cases[i].text), cases[i].fmt, &err);
        if (r != cases[i].code) print_error("case %lu: got %d (%s), want %d\n", (unsigned long)i, (int)r, r ? err.msg : "ok", (int)cases[i].code);
        assert_int_equal(r, cases[i].code);
        if (r == SIO_OK) { sio_mesh_free(&m); continue; }
        assert_null(m.v); assert_null(m.t);
        if (cases[i].line) {
            snprintf(want, sizeof want, "line %lu:", (unsigned long)cases[i].line);
            if (strstr(err.msg, want) == NULL) print_error("case %lu: message '%s' lacks '%s'\n", (unsigned long)i, err.msg, want);
            assert_non_null(strstr(err.msg, want));
            assert_int_equal(err.line, cases[i].line);
        }
    }
}

static void test_malformed_binary(void **state)
{
    unsigned char b[200]; sio_mesh m; sio_error err; size_t n;
    const char *h = "# vtk DataFile Version 3.0\nx\nBINARY\nDATASET POLYDATA\nPOINTS 1099511627776 float\n";
    (void)state;
    /* binary STL announcing 2^31 triangles */
    memset(b, 0, sizeof b); b[83] = 0x80;
    assert_int_equal(sio_read_mesh_mem(&m, b, 84 + 50, SIO_STL, &err), SIO_ERR_TRUNCATED);
    assert_non_null(strstr(err.msg, "byte 80"));
    /* binary VTK hostile count */
    n = strlen(h); memcpy(b, h, n); memset(b + n, 0, 24);
    assert_int_equal(sio_read_mesh_mem(&m, b, n + 24, SIO_VTK, &err), SIO_ERR_LIMIT);
    assert_non_null(strstr(err.msg, "byte "));
    h = "# vtk DataFile Version 3.0\nx\nBINARY\nDATASET POLYDATA\nPOINTS 100 float\n";
    n = strlen(h); memcpy(b, h, n); memset(b + n, 0, 24);
    assert_int_equal(sio_read_mesh_mem(&m, b, n + 24, SIO_VTK, &err), SIO_ERR_TRUNCATED);
    assert_non_null(strstr(err.msg, "byte "));
    /* binary VTK with a NaN point */
    h = "# vtk DataFile Version 3.0\nx\nBINARY\nDATASET POLYDATA\nPOINTS 1 float\n";
    n = strlen(h); memcpy(b, h, n); b[n] = 0x7f; b[n + 1] = 0xc0; b[n + 2] = 0; b[n + 3] = 0; memset(b + n + 4, 0, 8);
    assert_int_equal(sio_read_mesh_mem(&m, b, n + 12, SIO_VTK, &err), SIO_ERR_NONFINITE);
    assert_non_null(strstr(err.msg, "byte "));
}

/* offset where the last token of a text starts */
static size_t last_token_start(const unsigned char *s, size_t n)
{
    while (n && sio__isspace(s[n - 1])) n--;
    while (n && !sio__isspace(s[n - 1])) n--;
    return n;
}
/* Prefix ranges [lo, hi) that must fail to parse: inside a counted section. Elsewhere a
   prefix may be a legal file (a VTK file may stop after any section; an OBJ after any line;
   a truncated last number of a text file is still a number). */
typedef struct range { size_t lo, hi; } range;
static size_t find_at(const unsigned char *s, size_t n, const char *key)
{
    size_t k = strlen(key), i;
    for (i = 0; i + k <= n; i++) if (memcmp(s + i, key, k) == 0) return i;
    return n;
}
static int must_fail_ranges(sio_format f, const unsigned char *s, size_t n, size_t nt, range *rg)
{
    size_t p, q, e;
    switch (f) {
    case SIO_PLY: case SIO_STL: rg[0].lo = 0; rg[0].hi = n; return 1;
    case SIO_PLY_ASCII: case SIO_OFF: rg[0].lo = 0; rg[0].hi = last_token_start(s, n) + 1; return 1;
    case SIO_STL_ASCII: rg[0].lo = 0; rg[0].hi = find_at(s, n, "endsolid") + 8; return 1;
    case SIO_OBJ: return 0;
    case SIO_VTK: case SIO_VTK_ASCII:
        p = find_at(s, n, "POLYGONS");
        q = find_at(s, n, "POINT_DATA");
        rg[0].lo = 0; rg[0].hi = f == SIO_VTK ? p - 1 : last_token_start(s, p) + 1;
        rg[1].lo = p + 9;
        if (f == SIO_VTK) { e = p; while (s[e] != '\n') e++; rg[1].hi = e + 1 + 16 * nt; }
        else rg[1].hi = last_token_start(s, q) + 1;
        if (q == n) return 2;
        p = find_at(s, n, "SCALARS");
        rg[2].lo = p + 8; rg[2].hi = f == SIO_VTK ? n - 1 : last_token_start(s, n) + 1;
        return 3;
    default: return 0;
    }
}
static void test_truncation(void **state)
{
    size_t k, len;
    (void)state;
    for (k = 0; k < NFMT; k++) {
        int sc;
        for (sc = 0; sc < 2; sc++) {
            sio_mesh m, back; void *buf; size_t n; sio_error err; sio_format f = all_fmts[k];
            const unsigned char *s; range rg[4]; int nr, j, text = f != SIO_VTK && f != SIO_PLY && f != SIO_STL;
            size_t nfail = 0, nok = 0;
            if (sc && f != SIO_VTK && f != SIO_VTK_ASCII) continue;
            make_mesh(&m, 9, 14, 100 + k, sc);
            assert_int_equal(sio_write_mesh_mem(&buf, &n, &m, f, &err), SIO_OK);
            s = (const unsigned char *)buf;
            nr = must_fail_ranges(f, s, n, m.nt, rg);
            for (len = 0; len < n; len++) {
                unsigned char *cp = (unsigned char *)malloc(len + 1);   /* exact-size copy: ASan sees overreads */
                sio_result r; int must = 0;
                memcpy(cp, s, len);
                r = sio_read_mesh_mem(&back, len ? cp : NULL, len, f, &err);
                for (j = 0; j < nr; j++) if (len >= rg[j].lo && len < rg[j].hi) must = 1;
                if (must && r == SIO_OK) print_error("%s prefix %lu of %lu parsed\n", fmt_names[f], (unsigned long)len, (unsigned long)n);
                if (must) assert_int_not_equal(r, SIO_OK);
                if (r == SIO_OK) {   /* a legal prefix: consistent with the full mesh */
                    size_t i, cmp_t = 3 * back.nt, cmp_s = back.nv;
                    nok++;
                    assert_true(back.nv <= m.nv); assert_true(back.nt <= m.nt);
                    if (text && cmp_t) cmp_t -= 3;   /* the last number may be cut short */
                    if (text && cmp_s) cmp_s--;
                    if (f != SIO_STL_ASCII) for (i = 0; i < cmp_t; i++) assert_int_equal(back.t[i], m.t[i]);
                    if (f == SIO_VTK || f == SIO_VTK_ASCII) { assert_int_equal(back.nv, m.nv); assert_true(back.nt == 0 || back.nt == m.nt); }
                    if (f != SIO_OBJ && f != SIO_VTK && f != SIO_VTK_ASCII) { assert_int_equal(back.nv, m.nv); assert_int_equal(back.nt, m.nt); }
                    if (back.scalars) { assert_non_null(m.scalars); for (i = 0; i < cmp_s; i++) assert_near(back.scalars[i], m.scalars[i], 0); }
                    sio_mesh_free(&back);
                } else {
                    nfail++;
                    assert_null(back.v);
                    assert_true(strlen(err.msg) > 0);
                }
                free(cp);
            }
            assert_true(nfail > n / 2);
            assert_int_equal(sio_read_mesh_mem(&back, s, n, f, &err), SIO_OK);
            sio_mesh_free(&back);
            sio_free(buf);
            free_plain(&m);
        }
    }
}

static void test_alloc_failure(void **state)
{
    size_t k;
    (void)state;
    for (k = 0; k < NFMT; k++) {
        sio_mesh m, back; void *buf; size_t n; sio_error err; long i; sio_result r;
        make_mesh(&m, 40, 60, 300 + k, 1);
        for (i = 0;; i++) {   /* writer */
            tu_fail_after(i);
            r = sio_write_mesh_mem(&buf, &n, &m, all_fmts[k], &err);
            if (r == SIO_OK) break;
            assert_int_equal(r, SIO_ERR_NOMEM);
            assert_null(buf);
        }
        tu_fail_off();
        assert_true(i > 0);
        for (i = 0;; i++) {   /* reader */
            tu_fail_after(i);
            r = sio_read_mesh_mem(&back, buf, n, SIO_AUTO, &err);
            if (r == SIO_OK) break;
            assert_int_equal(r, SIO_ERR_NOMEM);
            assert_null(back.v);
        }
        tu_fail_off();
        assert_true(i > 0);
        check_same(&m, &back, all_fmts[k]);
        sio_mesh_free(&back);
        sio_free(buf);
        free_plain(&m);
    }
}

/* ---- real data: counts learnt from the header lines by the test itself */
static long header_count(const unsigned char *s, size_t n, const char *key, long *second)
{
    size_t kl = strlen(key), i;
    for (i = 0; i + kl < n; i++) {
        if ((i == 0 || s[i - 1] == '\n') && memcmp(s + i, key, kl) == 0 && s[i + kl] == ' ') {
            char tmp[64]; size_t j = 0; long a = -1, b = -1;
            while (j < 63 && i + kl + j < n && s[i + kl + j] != '\n') { tmp[j] = (char)s[i + kl + j]; j++; }
            tmp[j] = 0;
            if (sscanf(tmp, "%ld %ld", &a, &b) < 1) return -1;
            if (second) *second = b;
            return a;
        }
    }
    return -1;
}
static void test_real_meshes(void **state)
{
    static const char *const femurs[] = {"statismo/femur_meshes/VSD001_femur.vtk", "statismo/femur_meshes/VSD002_femur.vtk"};
    size_t f, i; int found = 0;
    (void)state;
    for (f = 0; f < 2; f++) {
        char *p = tu_data_path(femurs[f]); unsigned char *d; size_t n; sio_mesh m; sio_error err; long np, nc, nsz = -1;
        double lo[3] = {1e300, 1e300, 1e300}, hi[3] = {-1e300, -1e300, -1e300};
        if (!p) continue;
        found = 1;
        d = tu_read_file(p, &n);
        assert_non_null(d);
        np = header_count(d, n, "POINTS", NULL);
        nc = header_count(d, n, "POLYGONS", &nsz);
        assert_true(np > 15000 && np < 25000);   /* README: about 18.9k and 18.0k vertices */
        assert_int_equal(sio_read_mesh_file(&m, p, &err), SIO_OK);
        assert_int_equal(m.nv, (size_t)np);
        assert_int_equal(nsz, 4 * nc);          /* all triangles */
        assert_int_equal(m.nt, (size_t)nc);
        for (i = 0; i < 3 * m.nv; i++) { int j = (int)(i % 3); if (m.v[i] < lo[j]) lo[j] = m.v[i]; if (m.v[i] > hi[j]) hi[j] = m.v[i]; }
        for (i = 0; i < 3; i++) assert_true(hi[i] - lo[i] > 30 && hi[i] - lo[i] < 600);   /* a femur, in mm */
        assert_true(hi[2] - lo[2] > 300);                                                  /* long axis */
        /* closed genus-0 surface: V - E + F = 2 with E = 3F/2 */
        assert_int_equal((long)m.nv - (long)(3 * m.nt / 2) + (long)m.nt, 2);
        sio_mesh_free(&m);
        free(d); free(p);
    }
    for (f = 0; f < 17; f++) {
        char rel[64], *p; unsigned char *d; size_t n; sio_mesh m; sio_error err; long np, nl, nsz = -1;
        snprintf(rel, sizeof rel, "statismo/hand_polydata/hand-%lu.vtk", (unsigned long)f);
        p = tu_data_path(rel);
        if (!p) continue;
        found = 1;
        d = tu_read_file(p, &n);
        np = header_count(d, n, "POINTS", NULL);
        nl = header_count(d, n, "LINES", &nsz);
        assert_true(nl > 0);
        assert_int_equal(sio_read_mesh_file(&m, p, &err), SIO_OK);
        assert_int_equal(m.nv, (size_t)np);
        assert_int_equal(m.nt, 0);
        for (i = 0; i < m.nv; i++) assert_near(m.v[3 * i + 2], 0, 0);   /* 2-D outlines */
        sio_mesh_free(&m);
        free(d); free(p);
    }
    if (!found) skip();
}

static void test_misc(void **state)
{
    int r;
    (void)state;
    assert_int_equal(sio_format_from_path("a/b/c.VTK"), SIO_VTK);
    assert_int_equal(sio_format_from_path("x.ply"), SIO_PLY);
    assert_int_equal(sio_format_from_path("x.stl"), SIO_STL);
    assert_int_equal(sio_format_from_path("x.obj"), SIO_OBJ);
    assert_int_equal(sio_format_from_path("x.off"), SIO_OFF);
    assert_int_equal(sio_format_from_path("x.nii.gz"), SIO_AUTO);
    for (r = 0; r >= -11; r--) assert_true(strlen(sio_result_string((sio_result)r)) > 3);
}
/* Generated once with CPython's zlib (deflate level 6 Z_FIXED / level 9 / level 0 / full flush). */
static const char vec_plain[] = "model32 liver88 surface3 voxel99 vertebra83 femur20 adrenal47 voxel31 mesh69 adrenal73 vertebra1 vertebra52 spleen23 mesh20 adrenal17 model79 voxel16 kidney0 femur26 vertebra21 kidney37 liver25 surface86 vertebra23 vertebra49 spleen2 liver53 kidney18 spleen8 liver38 model75 femur76 liver8 spleen45 spleen61 liver23 voxel60 kidney7 spleen2 liver51 femur70 mesh46 mesh74 femur57 femur90 kidney79 vertebra15 vertebra59 liver65 liver67 spleen99 voxel13 model95 liver37 femur55 adrenal26 liver65 model46 kidney43 spleen89 surface11 spleen87 liver39 kidney10 kidney92 spleen61 kidney92 femur10 model68 mesh4 vertebra94 model44 spleen58 mesh18 femur81 femur63 liver26 kidney93 model16 mesh13 kidney55 liver19 femur53 spleen18 voxel79 kidney66 voxel62 liver61 spleen37 voxel51 kidney14 mesh68 kidney80 voxel43 kidney11 voxel34 surface70 surface46 adrenal99 liver88 model84 femur97 spleen46 surface90 spleen62 spleen98 spleen43 kidney74 femur60 surface99 spleen41 spleen59 spleen64 liver44 spleen82 liver94 mesh44 kidney88 voxel46 liver66 kidney67 kidney25 liver61 spleen88 adrenal92 mesh21 model99 model66 mesh38 model70 spleen92 femur25 kidney75 voxel79 kidney28 kidney80 femur60 vertebra21 femur17 adrenal40 kidney61 vertebra70 femur53 voxel44 mesh84 model9 model26 vertebra91 liver0 liver51 spleen52 adrenal88 surface47 femur70 model38 adrenal37 surface65 liver74 spleen45 kidney53 mesh72 surface47 voxel18 kidney76 mesh72 voxel25 kidney77 adrenal44 femur48 adrenal41 model78 surface18 liver80 model48 mesh55 vertebra63 spleen61 mesh49 kidney76 model33 spleen63 spleen53 femur40 spleen62 spleen18 voxel3 adrenal84 model56 vertebra37 femur17 mesh1 voxel68 surface35 vertebra60 femur31 voxel34 kidney92 spleen37 voxel77 voxel66 model95 adrenal2 kidney38 spleen68 liver78 spleen93 surface3 voxel44 liver87 model16 femur0 spleen70 voxel87 adrenal87 surface24 femur54 mesh76 model88 voxel49 voxel50 vertebra37 voxel97 adrenal38 femur88 mesh74 spleen82 voxel39 kidney21 voxel88 surface63 liver68 kidney54 model69 femur8 vertebra34 adrenal8 femur42 mesh8 mesh89 voxel6 adrenal15 vertebra78 adrenal91 kidney37 voxel19 kidney78 kidney52 kidney8 model27 femur71 adrenal84 mesh95 adrenal35 femur73 model15 mesh79 kidney1 mesh11 liver87 model62 voxel45 liver7 kidney89 spleen19 model80 surface37 surface70 model28 spleen8 surface30 spleen96 spleen66 kidney30 liver58 mesh22 kidney91 femur83 liver10 model85 femur11 adrenal64 model58 vertebra49 voxel61 liver13 surface3 surface92 mesh6 kidney54 vertebra95 adrenal10 voxel27 kidney89 model48 liver30 spleen42 model90 liver49 mesh17 liver82";
static const unsigned char vec_fixed[986] = {203,205,79,73,205,49,54,82,200,201,44,75,45,178,176,80,40,46,45,74,75,76,78,53,86,40,203,175,72,205,177,180,84,0,10,151,164,38,21,37,90,24,43,164,165,230,150,22,25,25,40,36,166,20,165,230,37,230,152,152,67,20,25,27,42,228,166,22,103,152,89,194,36,204,141,225,186,12,225,44,83,35,133,226,130,156,212,212,60,35,99,176,114,132,57,134,230,10,185,32,87,152,91,66,204,51,52,83,200,206,76,201,75,173,52,128,218,104,6,55,196,200,16,42,101,108,14,113,177,145,41,204,197,22,72,170,16,246,155,88,194,108,133,168,55,53,134,26,96,104,1,149,176,128,72,24,91,64,29,97,10,177,212,220,12,26,36,80,101,38,166,80,134,153,33,212,102,104,16,153,25,64,77,52,71,179,201,16,106,144,1,216,187,38,102,96,202,220,4,34,106,106,14,161,45,225,186,17,33,109,104,138,8,52,75,136,97,102,166,80,26,102,137,37,44,172,140,33,206,182,132,42,48,134,154,107,106,10,11,93,35,51,184,17,96,149,38,176,208,53,49,134,133,128,37,44,12,13,13,97,66,208,224,53,182,132,5,23,204,157,150,70,136,112,128,139,128,173,4,42,1,91,96,102,1,241,48,220,19,150,38,80,155,77,160,90,77,33,42,128,81,0,214,104,1,13,41,51,99,104,200,194,92,104,9,245,156,33,36,236,12,97,113,103,10,245,172,161,37,212,179,48,159,0,77,4,135,138,57,204,217,102,102,208,72,130,70,138,25,204,131,198,208,180,107,10,243,133,161,9,36,17,91,64,249,22,6,16,5,38,240,4,99,8,77,237,38,176,208,2,198,44,148,5,12,83,104,104,91,90,194,115,18,216,233,22,208,248,182,132,69,28,80,41,84,19,48,234,161,33,9,11,82,75,120,98,131,89,10,75,46,102,112,171,44,97,9,218,4,230,21,83,152,136,153,9,196,110,120,56,91,64,125,109,9,241,27,80,28,234,55,104,48,153,192,146,6,44,192,129,201,11,194,48,50,69,11,47,160,22,152,15,141,32,217,215,16,154,240,44,161,177,14,137,35,120,54,130,121,14,150,58,128,38,66,189,100,138,22,71,70,72,65,14,243,44,82,126,135,164,45,115,120,161,3,75,136,102,136,162,197,220,0,158,14,32,254,130,248,215,2,154,238,160,46,68,42,70,44,161,121,216,0,158,85,161,65,105,4,179,6,81,18,154,152,35,242,49,184,172,132,135,4,48,13,65,213,192,178,167,185,9,162,180,128,38,85,72,97,103,110,132,100,28,36,227,194,124,109,110,6,83,1,22,71,132,19,194,203,208,68,96,2,183,217,4,26,248,230,112,87,26,66,139,49,11,168,43,77,32,89,204,20,81,148,152,25,35,50,46,56,53,88,34,57,0,236,49,184,2,24,195,20,90,228,155,96,164,84,88,70,51,134,135,23,52,172,77,17,129,12,43,138,64,197,59,40,247,66,115,34,162,138,65,114,27,52,2,141,17,121,12,173,180,129,229,87,115,40,109,102,6,47,247,96,229,28,172,102,128,101,34,51,104,144,152,195,4,128,197,9,106,237,102,2,205,48,22,230,240,114,6,236,12,152,119,205,161,101,128,5,60,42,44,224,81,110,4,43,200,33,105,13,22,136,240,172,5,45,159,77,13,144,195,3,82,167,194,77,51,134,21,128,22,176,186,1,158,111,33,193,0,207,34,208,112,65,164,74,88,89,9,47,175,76,161,17,96,6,45,19,45,16,246,154,192,93,15,141,78,72,14,134,88,106,1,117,40,188,4,67,170,125,204,17,153,30,169,222,133,36,95,120,234,129,59,0,22,1,208,18,192,8,150,111,12,145,211,8,208,70,68,148,25,195,234,90,88,57,111,10,9,7,120,165,3,73,56,134,168,177,100,6,13,29,19,88,166,131,217,11,43,7,13,161,25,222,2,94,104,34,114,42,44,23,27,33,170,127,152,26,120,137,101,6,75,64,176,98,209,24,86,78,64,130,204,8,230,83,75,104,233,100,1,141,12,88,13,104,1,245,151,33,220,235,102,176,236,97,129,220,50,129,4,60,212,123,134,72,169,19,86,214,67,34,202,12,17,197,240,2,12,30,134,134,208,52,106,132,20,12,176,18,0,82,133,195,252,5,138,118,112,150,129,250,6,232,0,112,240,66,171,122,11,35,0};
static const unsigned char vec_dynamic[768] = {101,86,91,114,27,49,12,187,202,30,97,245,162,168,227,184,205,102,154,169,237,116,236,38,211,222,190,178,8,80,138,251,229,141,86,43,18,32,0,229,242,254,114,156,83,220,206,111,159,199,77,117,187,127,220,94,79,223,143,180,125,190,255,57,206,173,109,125,249,247,241,237,118,210,180,189,30,151,143,91,220,183,211,203,237,184,158,206,185,218,166,20,182,203,113,255,33,141,47,106,242,175,130,63,149,184,221,127,157,143,227,26,211,216,62,207,9,117,187,60,186,168,205,206,11,178,253,124,123,185,30,127,119,84,20,63,36,6,188,74,213,58,142,133,29,235,178,107,214,207,141,85,109,127,73,56,32,40,94,168,189,72,138,38,138,21,173,2,74,176,45,23,60,72,64,101,80,36,59,78,172,79,149,2,14,218,7,220,44,227,167,102,91,45,213,126,155,127,61,153,14,101,146,214,236,48,41,248,101,145,70,174,146,181,221,176,33,225,220,82,200,110,20,63,98,236,204,100,55,39,50,208,200,97,8,92,2,189,169,145,46,246,217,226,228,193,87,70,201,190,101,20,16,53,192,14,162,101,84,206,248,180,216,142,62,130,241,161,130,41,73,96,150,29,54,128,11,198,93,224,236,10,192,134,6,176,68,210,79,28,172,84,182,45,130,33,97,40,66,128,9,218,45,68,17,178,137,88,241,183,238,182,33,187,96,2,212,158,201,86,159,44,158,58,167,96,187,53,119,210,104,93,49,239,198,193,245,173,248,168,143,30,76,146,210,230,98,99,81,202,69,188,84,163,160,51,161,20,174,72,182,218,206,179,2,117,51,108,125,29,216,64,83,166,52,72,120,151,151,61,196,242,196,87,255,132,8,163,217,55,64,120,13,83,183,25,185,141,8,142,234,232,39,2,82,121,154,81,92,40,39,216,197,239,166,173,234,161,67,33,202,140,150,186,187,14,12,151,225,85,232,14,29,46,49,210,224,225,221,173,10,42,35,203,204,36,204,117,250,120,100,165,51,209,53,132,61,180,103,205,51,45,32,85,11,187,26,151,227,204,184,68,93,133,59,198,250,228,105,66,134,8,178,87,206,32,191,122,151,1,49,166,232,50,155,197,202,140,18,73,211,184,67,13,109,105,96,0,243,13,124,40,136,252,252,159,82,105,180,228,124,129,235,50,73,102,20,61,226,253,225,94,56,113,94,49,75,111,24,96,154,30,123,74,27,250,181,226,87,196,115,143,57,199,155,129,38,18,80,82,185,208,227,228,235,237,150,97,24,173,158,51,163,13,194,173,200,0,245,81,168,143,60,50,200,77,107,36,209,173,133,124,46,251,202,135,221,169,126,90,98,0,42,239,6,247,173,209,224,22,1,47,83,149,204,74,207,171,130,1,8,50,81,103,221,236,221,99,156,230,96,43,170,104,212,19,108,185,125,234,52,253,114,239,154,124,93,61,222,0,7,128,4,136,244,77,88,53,210,43,206,145,37,222,181,204,249,98,60,248,165,99,194,9,95,167,36,96,39,211,116,172,203,28,12,48,188,122,104,78,167,210,197,113,94,255,220,227,137,37,20,16,99,49,49,39,140,178,72,164,13,233,164,24,6,111,64,5,174,224,208,133,246,208,245,63,19,35,30,240,194,162,78,102,189,13,74,230,136,61,192,156,195,0,141,198,133,6,38,128,93,225,196,245,24,251,176,12,208,244,6,6,189,184,234,53,254,3};
static const unsigned char vec_stored[1005] = {1,232,3,23,252,109,111,100,101,108,51,50,32,108,105,118,101,114,56,56,32,115,117,114,102,97,99,101,51,32,118,111,120,101,108,57,57,32,118,101,114,116,101,98,114,97,56,51,32,102,101,109,117,114,50,48,32,97,100,114,101,110,97,108,52,55,32,118,111,120,101,108,51,49,32,109,101,115,104,54,57,32,97,100,114,101,110,97,108,55,51,32,118,101,114,116,101,98,114,97,49,32,118,101,114,116,101,98,114,97,53,50,32,115,112,108,101,101,110,50,51,32,109,101,115,104,50,48,32,97,100,114,101,110,97,108,49,55,32,109,111,100,101,108,55,57,32,118,111,120,101,108,49,54,32,107,105,100,110,101,121,48,32,102,101,109,117,114,50,54,32,118,101,114,116,101,98,114,97,50,49,32,107,105,100,110,101,121,51,55,32,108,105,118,101,114,50,53,32,115,117,114,102,97,99,101,56,54,32,118,101,114,116,101,98,114,97,50,51,32,118,101,114,116,101,98,114,97,52,57,32,115,112,108,101,101,110,50,32,108,105,118,101,114,53,51,32,107,105,100,110,101,121,49,56,32,115,112,108,101,101,110,56,32,108,105,118,101,114,51,56,32,109,111,100,101,108,55,53,32,102,101,109,117,114,55,54,32,108,105,118,101,114,56,32,115,112,108,101,101,110,52,53,32,115,112,108,101,101,110,54,49,32,108,105,118,101,114,50,51,32,118,111,120,101,108,54,48,32,107,105,100,110,101,121,55,32,115,112,108,101,101,110,50,32,108,105,118,101,114,53,49,32,102,101,109,117,114,55,48,32,109,101,115,104,52,54,32,109,101,115,104,55,52,32,102,101,109,117,114,53,55,32,102,101,109,117,114,57,48,32,107,105,100,110,101,121,55,57,32,118,101,114,116,101,98,114,97,49,53,32,118,101,114,116,101,98,114,97,53,57,32,108,105,118,101,114,54,53,32,108,105,118,101,114,54,55,32,115,112,108,101,101,110,57,57,32,118,111,120,101,108,49,51,32,109,111,100,101,108,57,53,32,108,105,118,101,114,51,55,32,102,101,109,117,114,53,53,32,97,100,114,101,110,97,108,50,54,32,108,105,118,101,114,54,53,32,109,111,100,101,108,52,54,32,107,105,100,110,101,121,52,51,32,115,112,108,101,101,110,56,57,32,115,117,114,102,97,99,101,49,49,32,115,112,108,101,101,110,56,55,32,108,105,118,101,114,51,57,32,107,105,100,110,101,121,49,48,32,107,105,100,110,101,121,57,50,32,115,112,108,101,101,110,54,49,32,107,105,100,110,101,121,57,50,32,102,101,109,117,114,49,48,32,109,111,100,101,108,54,56,32,109,101,115,104,52,32,118,101,114,116,101,98,114,97,57,52,32,109,111,100,101,108,52,52,32,115,112,108,101,101,110,53,56,32,109,101,115,104,49,56,32,102,101,109,117,114,56,49,32,102,101,109,117,114,54,51,32,108,105,118,101,114,50,54,32,107,105,100,110,101,121,57,51,32,109,111,100,101,108,49,54,32,109,101,115,104,49,51,32,107,105,100,110,101,121,53,53,32,108,105,118,101,114,49,57,32,102,101,109,117,114,53,51,32,115,112,108,101,101,110,49,56,32,118,111,120,101,108,55,57,32,107,105,100,110,101,121,54,54,32,118,111,120,101,108,54,50,32,108,105,118,101,114,54,49,32,115,112,108,101,101,110,51,55,32,118,111,120,101,108,53,49,32,107,105,100,110,101,121,49,52,32,109,101,115,104,54,56,32,107,105,100,110,101,121,56,48,32,118,111,120,101,108,52,51,32,107,105,100,110,101,121,49,49,32,118,111,120,101,108,51,52,32,115,117,114,102,97,99,101,55,48,32,115,117,114,102,97,99,101,52,54,32,97,100,114,101,110,97,108,57,57,32,108,105,118,101,114,56,56,32,109,111,100,101,108,56,52,32,102,101,109,117,114,57,55,32,115,112,108,101,101,110,52,54,32,115,117,114,102,97,99,101,57,48,32,115,112,108,101,101,110,54,50,32,115,112,108,101,101,110,57,56,32,115,112,108,101,101,110,52,51,32,107,105,100,110,101,121,55,52,32,102,101,109,117,114,54,48,32,115,117,114,102,97,99,101,57,57,32,115,112,108,101,101,110,52,49,32,115,112,108,101,101,110,53,57,32,115,112,108,101,101,110,54,52,32,108,105,118,101,114,52,52,32,115,112,108,101,101,110,56,50,32,108,105,118,101,114,57,52,32,109};
static const unsigned char vec_multi[868] = {92,84,91,146,27,33,12,188,10,71,24,241,16,232,56,78,204,86,182,50,246,166,198,217,173,228,246,33,168,155,113,249,107,24,33,212,234,86,195,237,227,218,247,20,195,254,254,213,143,214,194,227,243,120,187,124,239,41,124,125,252,233,187,89,24,225,223,253,219,113,105,41,188,245,219,231,17,183,112,185,30,253,126,217,115,245,164,36,225,214,31,63,212,184,81,211,58,37,107,85,98,120,252,218,123,191,199,52,211,207,58,82,195,237,127,23,213,188,158,104,248,249,126,189,247,191,27,16,117,21,137,130,173,84,189,227,88,216,113,123,202,58,241,179,17,213,243,75,66,1,105,216,104,190,145,26,154,40,14,90,21,146,32,45,23,44,84,128,12,137,116,67,197,250,130,36,40,180,77,186,89,231,167,102,143,150,234,95,91,167,79,165,165,156,162,153,23,211,130,47,65,140,90,37,111,219,144,144,80,183,20,170,27,117,149,152,153,153,234,230,68,5,140,26,138,48,4,121,147,81,46,246,105,241,212,97,69,38,228,72,153,0,218,156,240,34,97,25,200,25,71,139,103,140,17,204,131,13,74,105,130,178,236,208,64,78,92,59,225,236,10,200,138,129,44,153,140,138,83,149,202,182,85,49,36,12,69,73,48,193,187,133,44,36,187,137,27,254,219,230,9,121,25,70,224,246,76,181,198,100,177,26,154,66,109,179,117,147,102,235,13,243,54,14,110,164,226,208,24,61,148,164,164,182,204,70,80,218,69,23,148,209,208,153,84,10,35,154,29,123,233,220,192,218,156,219,136,131,27,100,202,180,6,5,31,246,242,69,44,47,122,141,35,100,24,253,250,10,140,103,152,186,207,104,93,35,146,163,59,70,69,80,42,47,51,138,79,146,147,236,211,125,119,111,213,245,232,208,136,122,62,45,117,91,62,112,94,206,183,193,119,232,240,233,25,49,220,225,13,87,245,31,0,0,0,255,255,85,84,237,114,194,48,12,123,149,60,66,157,15,39,121,28,54,194,141,91,129,93,25,220,246,246,11,177,236,116,191,232,181,142,36,75,10,228,238,95,107,107,215,228,221,225,184,181,235,97,45,197,221,31,219,233,240,222,98,118,167,118,121,108,121,113,151,219,177,173,161,232,76,200,58,195,201,173,231,103,219,114,4,80,76,238,243,124,188,182,223,20,220,165,221,63,178,223,193,61,111,63,109,165,130,137,204,58,49,222,123,61,153,179,242,196,40,10,162,49,71,18,45,217,84,118,184,161,160,64,101,159,125,161,166,228,250,203,239,246,182,29,56,64,27,211,248,20,235,78,192,88,204,6,244,161,139,23,226,69,191,120,60,116,186,161,54,152,95,81,64,18,27,97,128,113,148,7,31,201,9,54,201,97,167,109,145,209,128,161,16,161,173,42,97,128,109,25,191,12,209,53,169,2,143,35,61,31,136,133,37,89,95,212,96,212,2,210,141,21,211,178,128,17,139,12,93,183,71,62,230,138,69,81,44,114,143,80,82,148,248,160,167,192,152,238,238,248,77,203,222,143,241,170,26,90,151,58,48,138,132,101,237,41,232,66,208,136,60,124,153,173,236,25,13,233,172,53,74,8,128,43,48,39,111,52,245,136,211,15,58,33,45,16,202,58,68,51,150,108,133,171,164,238,106,125,173,61,38,64,3,40,34,196,235,189,161,125,71,58,227,140,172,55,64,70,2,252,79,226,131,98,75,81,137,254,167,196,112,39,234,165,83,222,170,229,172,200,98,177,188,45,54,189,197,94,75,49,235,168,169,87,214,2,177,46,189,8,83,18,203,188,110,218,93,17,175,17,6,1,188,96,47,178,213,89,175,199,140,69,27,194,88,143,118,237,196,67,149,160,120,70,172,135,167,135,132,142,250,157,13,250,15,48,112,109,175,87,236,227,202,96,155,46,96,216,155,97,175,255,3};
static const unsigned char vec_zlib[774] = {120,218,101,86,91,114,27,49,12,187,202,30,97,245,162,168,227,184,205,102,154,169,237,116,236,38,211,222,190,178,8,80,138,251,229,141,86,43,18,32,0,229,242,254,114,156,83,220,206,111,159,199,77,117,187,127,220,94,79,223,143,180,125,190,255,57,206,173,109,125,249,247,241,237,118,210,180,189,30,151,143,91,220,183,211,203,237,184,158,206,185,218,166,20,182,203,113,255,33,141,47,106,242,175,130,63,149,184,221,127,157,143,227,26,211,216,62,207,9,117,187,60,186,168,205,206,11,178,253,124,123,185,30,127,119,84,20,63,36,6,188,74,213,58,142,133,29,235,178,107,214,207,141,85,109,127,73,56,32,40,94,168,189,72,138,38,138,21,173,2,74,176,45,23,60,72,64,101,80,36,59,78,172,79,149,2,14,218,7,220,44,227,167,102,91,45,213,126,155,127,61,153,14,101,146,214,236,48,41,248,101,145,70,174,146,181,221,176,33,225,220,82,200,110,20,63,98,236,204,100,55,39,50,208,200,97,8,92,2,189,169,145,46,246,217,226,228,193,87,70,201,190,101,20,16,53,192,14,162,101,84,206,248,180,216,142,62,130,241,161,130,41,73,96,150,29,54,128,11,198,93,224,236,10,192,134,6,176,68,210,79,28,172,84,182,45,130,33,97,40,66,128,9,218,45,68,17,178,137,88,241,183,238,182,33,187,96,2,212,158,201,86,159,44,158,58,167,96,187,53,119,210,104,93,49,239,198,193,245,173,248,168,143,30,76,146,210,230,98,99,81,202,69,188,84,163,160,51,161,20,174,72,182,218,206,179,2,117,51,108,125,29,216,64,83,166,52,72,120,151,151,61,196,242,196,87,255,132,8,163,217,55,64,120,13,83,183,25,185,141,8,142,234,232,39,2,82,121,154,81,92,40,39,216,197,239,166,173,234,161,67,33,202,140,150,186,187,14,12,151,225,85,232,14,29,46,49,210,224,225,221,173,10,42,35,203,204,36,204,117,250,120,100,165,51,209,53,132,61,180,103,205,51,45,32,85,11,187,26,151,227,204,184,68,93,133,59,198,250,228,105,66,134,8,178,87,206,32,191,122,151,1,49,166,232,50,155,197,202,140,18,73,211,184,67,13,109,105,96,0,243,13,124,40,136,252,252,159,82,105,180,228,124,129,235,50,73,102,20,61,226,253,225,94,56,113,94,49,75,111,24,96,154,30,123,74,27,250,181,226,87,196,115,143,57,199,155,129,38,18,80,82,185,208,227,228,235,237,150,97,24,173,158,51,163,13,194,173,200,0,245,81,168,143,60,50,200,77,107,36,209,173,133,124,46,251,202,135,221,169,126,90,98,0,42,239,6,247,173,209,224,22,1,47,83,149,204,74,207,171,130,1,8,50,81,103,221,236,221,99,156,230,96,43,170,104,212,19,108,185,125,234,52,253,114,239,154,124,93,61,222,0,7,128,4,136,244,77,88,53,210,43,206,145,37,222,181,204,249,98,60,248,165,99,194,9,95,167,36,96,39,211,116,172,203,28,12,48,188,122,104,78,167,210,197,113,94,255,220,227,137,37,20,16,99,49,49,39,140,178,72,164,13,233,164,24,6,111,64,5,174,224,208,133,246,208,245,63,19,35,30,240,194,162,78,102,189,13,74,230,136,61,192,156,195,0,141,198,133,6,38,128,93,225,196,245,24,251,176,12,208,244,6,6,189,184,234,53,254,3,109,71,101,169};
static const unsigned char vec_gzip[813] = {31,139,8,30,0,0,0,0,0,3,4,0,97,98,1,2,110,97,109,101,46,110,105,105,0,97,32,99,111,109,109,101,110,116,0,81,217,101,86,91,114,27,49,12,187,202,30,97,245,162,168,227,184,205,102,154,169,237,116,236,38,211,222,190,178,8,80,138,251,229,141,86,43,18,32,0,229,242,254,114,156,83,220,206,111,159,199,77,117,187,127,220,94,79,223,143,180,125,190,255,57,206,173,109,125,249,247,241,237,118,210,180,189,30,151,143,91,220,183,211,203,237,184,158,206,185,218,166,20,182,203,113,255,33,141,47,106,242,175,130,63,149,184,221,127,157,143,227,26,211,216,62,207,9,117,187,60,186,168,205,206,11,178,253,124,123,185,30,127,119,84,20,63,36,6,188,74,213,58,142,133,29,235,178,107,214,207,141,85,109,127,73,56,32,40,94,168,189,72,138,38,138,21,173,2,74,176,45,23,60,72,64,101,80,36,59,78,172,79,149,2,14,218,7,220,44,227,167,102,91,45,213,126,155,127,61,153,14,101,146,214,236,48,41,248,101,145,70,174,146,181,221,176,33,225,220,82,200,110,20,63,98,236,204,100,55,39,50,208,200,97,8,92,2,189,169,145,46,246,217,226,228,193,87,70,201,190,101,20,16,53,192,14,162,101,84,206,248,180,216,142,62,130,241,161,130,41,73,96,150,29,54,128,11,198,93,224,236,10,192,134,6,176,68,210,79,28,172,84,182,45,130,33,97,40,66,128,9,218,45,68,17,178,137,88,241,183,238,182,33,187,96,2,212,158,201,86,159,44,158,58,167,96,187,53,119,210,104,93,49,239,198,193,245,173,248,168,143,30,76,146,210,230,98,99,81,202,69,188,84,163,160,51,161,20,174,72,182,218,206,179,2,117,51,108,125,29,216,64,83,166,52,72,120,151,151,61,196,242,196,87,255,132,8,163,217,55,64,120,13,83,183,25,185,141,8,142,234,232,39,2,82,121,154,81,92,40,39,216,197,239,166,173,234,161,67,33,202,140,150,186,187,14,12,151,225,85,232,14,29,46,49,210,224,225,221,173,10,42,35,203,204,36,204,117,250,120,100,165,51,209,53,132,61,180,103,205,51,45,32,85,11,187,26,151,227,204,184,68,93,133,59,198,250,228,105,66,134,8,178,87,206,32,191,122,151,1,49,166,232,50,155,197,202,140,18,73,211,184,67,13,109,105,96,0,243,13,124,40,136,252,252,159,82,105,180,228,124,129,235,50,73,102,20,61,226,253,225,94,56,113,94,49,75,111,24,96,154,30,123,74,27,250,181,226,87,196,115,143,57,199,155,129,38,18,80,82,185,208,227,228,235,237,150,97,24,173,158,51,163,13,194,173,200,0,245,81,168,143,60,50,200,77,107,36,209,173,133,124,46,251,202,135,221,169,126,90,98,0,42,239,6,247,173,209,224,22,1,47,83,149,204,74,207,171,130,1,8,50,81,103,221,236,221,99,156,230,96,43,170,104,212,19,108,185,125,234,52,253,114,239,154,124,93,61,222,0,7,128,4,136,244,77,88,53,210,43,206,145,37,222,181,204,249,98,60,248,165,99,194,9,95,167,36,96,39,211,116,172,203,28,12,48,188,122,104,78,167,210,197,113,94,255,220,227,137,37,20,16,99,49,49,39,140,178,72,164,13,233,164,24,6,111,64,5,174,224,208,133,246,208,245,63,19,35,30,240,194,162,78,102,189,13,74,230,136,61,192,156,195,0,141,198,133,6,38,128,93,225,196,245,24,251,176,12,208,244,6,6,189,184,234,53,254,3,57,17,32,212,11,10,0,0};

/* ================================================================ inflate / deflate */
static void check_vector(const unsigned char *z, size_t zn, int wrapper, size_t pn)
{
    unsigned char out[4096]; size_t got = 0, used = 0, k; sio_error err; sio_result r;
    r = sio_inflate(out, sizeof out, &got, z, zn, wrapper, &used, &err);
    if (r) print_error("inflate: %s\n", err.msg);
    assert_int_equal(r, SIO_OK);
    assert_int_equal(got, pn);
    assert_memory_equal(out, vec_plain, pn);
    assert_int_equal(used, zn);
    /* output cap one byte short */
    assert_int_equal(sio_inflate(out, pn - 1, &got, z, zn, wrapper, NULL, &err), SIO_ERR_CAPACITY);
    /* every prefix fails (raw streams may only succeed once the final block is complete) */
    for (k = 0; k < zn; k++) {
        unsigned char *cp = (unsigned char *)malloc(k + 1);
        memcpy(cp, z, k);
        r = sio_inflate(out, sizeof out, &got, cp, k, wrapper, NULL, &err);
        if (r == SIO_OK) { assert_int_equal(wrapper, SIO_INFLATE_RAW); assert_int_equal(got, pn); assert_memory_equal(out, vec_plain, pn); }
        free(cp);
    }
}
static void test_inflate_vectors(void **state)
{
    unsigned char bad[sizeof vec_gzip]; unsigned char out[4096]; size_t got; sio_error err;
    (void)state;
    check_vector(vec_fixed, sizeof vec_fixed, SIO_INFLATE_RAW, strlen(vec_plain));
    check_vector(vec_dynamic, sizeof vec_dynamic, SIO_INFLATE_RAW, strlen(vec_plain));
    check_vector(vec_stored, sizeof vec_stored, SIO_INFLATE_RAW, 1000);
    check_vector(vec_multi, sizeof vec_multi, SIO_INFLATE_RAW, strlen(vec_plain));
    check_vector(vec_zlib, sizeof vec_zlib, SIO_INFLATE_ZLIB, strlen(vec_plain));
    check_vector(vec_zlib, sizeof vec_zlib, SIO_INFLATE_AUTO, strlen(vec_plain));
    check_vector(vec_gzip, sizeof vec_gzip, SIO_INFLATE_GZIP, strlen(vec_plain));
    check_vector(vec_gzip, sizeof vec_gzip, SIO_INFLATE_AUTO, strlen(vec_plain));
    /* corrupted CRC32, ISIZE, header CRC, payload */
    memcpy(bad, vec_gzip, sizeof bad); bad[sizeof bad - 8] ^= 1;
    assert_int_equal(sio_inflate(out, sizeof out, &got, bad, sizeof bad, SIO_INFLATE_GZIP, NULL, &err), SIO_ERR_CHECKSUM);
    memcpy(bad, vec_gzip, sizeof bad); bad[sizeof bad - 1] ^= 1;
    assert_int_equal(sio_inflate(out, sizeof out, &got, bad, sizeof bad, SIO_INFLATE_GZIP, NULL, &err), SIO_ERR_CHECKSUM);
    memcpy(bad, vec_gzip, sizeof bad); bad[12] ^= 1;
    assert_int_equal(sio_inflate(out, sizeof out, &got, bad, sizeof bad, SIO_INFLATE_GZIP, NULL, &err), SIO_ERR_CHECKSUM);
    memcpy(bad, vec_gzip, sizeof bad); bad[3] |= 0x80;
    assert_int_equal(sio_inflate(out, sizeof out, &got, bad, sizeof bad, SIO_INFLATE_GZIP, NULL, &err), SIO_ERR_MALFORMED);
    {
        unsigned char z[sizeof vec_zlib]; memcpy(z, vec_zlib, sizeof z); z[sizeof z - 1] ^= 0x10;
        assert_int_equal(sio_inflate(out, sizeof out, &got, z, sizeof z, SIO_INFLATE_ZLIB, NULL, &err), SIO_ERR_CHECKSUM);
    }
    {   /* block type 3 is invalid; a distance before the start is invalid */
        static const unsigned char t3[] = {0x07, 0x00};
        static const unsigned char far[] = {0x03, 0x02, 0x00};   /* fixed block: length 3 at distance 1 with no output yet */
        assert_int_equal(sio_inflate(out, sizeof out, &got, t3, sizeof t3, SIO_INFLATE_RAW, NULL, &err), SIO_ERR_MALFORMED);
        assert_int_equal(sio_inflate(out, sizeof out, &got, far, sizeof far, SIO_INFLATE_RAW, NULL, &err), SIO_ERR_MALFORMED);
        assert_non_null(strstr(err.msg, "distance"));
    }
    /* fuzz-ish: random bit flips never crash and never exceed the cap */
    {
        uint64_t seed = 99; int it;
        for (it = 0; it < 2000; it++) {
            unsigned char z[sizeof vec_dynamic]; sio_result r;
            memcpy(z, vec_dynamic, sizeof z);
            z[tu_rng_next(&seed) % sizeof z] ^= (unsigned char)(1u << (tu_rng_next(&seed) % 8));
            r = sio_inflate(out, 3000, &got, z, sizeof z, SIO_INFLATE_RAW, NULL, &err);
            if (r == SIO_OK) assert_true(got <= 3000);
        }
    }
}

static void test_gzip_roundtrip(void **state)
{
    static const size_t sizes[] = {0, 1, 2, 3, 100, 1000, 70000, 300000};
    uint64_t seed = 5; size_t s;
    (void)state;
    for (s = 0; s < sizeof sizes / sizeof sizes[0]; s++) {
        size_t n = sizes[s], i, got = 0; unsigned char *d = (unsigned char *)malloc(n + 1), *back = (unsigned char *)malloc(n + 1);
        void *z; size_t zn; sio_error err; int mode;
        for (mode = 0; mode < 3; mode++) {
            for (i = 0; i < n; i++) {   /* random, runs (label-like), text-like */
                if (mode == 0) d[i] = (unsigned char)tu_rng_next(&seed);
                else if (mode == 1) d[i] = (unsigned char)(((i / 37) % 5 == 0) ? 1 : 0);
                else d[i] = (unsigned char)("abcabdabeab"[tu_rng_next(&seed) % 11]);
            }
            assert_int_equal(sio_gzip_mem(&z, &zn, d, n, &err), SIO_OK);
            assert_int_equal(sio_inflate(back, n, &got, z, zn, SIO_INFLATE_GZIP, NULL, &err), SIO_OK);
            assert_int_equal(got, n);
            if (n) assert_memory_equal(back, d, n);
            if (mode == 1 && n >= 1000) assert_true(zn * 10 < n);   /* runs compress well */
            sio_free(z);
        }
        free(d); free(back);
    }
}

/* ================================================================ volumes */
#ifdef SIO_WORLD_LPS
#define WS (-1.0)   /* expected x and y flip sign in the LPS build (make check-io-lps) */
#else
#define WS 1.0
#endif
static void rot_dir(double *d, double ang, int flip)
{   /* rotation about (1,1,1)/sqrt3 by ang; flip negates the third column */
    double c = cos(ang), s = sin(ang), u[3] = {0.5773502691896258, 0.5773502691896258, 0.5773502691896258}; int i, j;
    for (i = 0; i < 3; i++) for (j = 0; j < 3; j++) {
        double e = (i == j ? c : 0) + (1 - c) * u[i] * u[j];
        if (i != j) { int k = 3 - i - j; double sg = ((j - i + 3) % 3 == 1) ? -1 : 1; e += sg * s * u[k]; }
        d[3 * i + j] = e * (flip && j == 2 ? -1 : 1);
    }
}
static void make_volume(sio_volume *v, size_t nx, size_t ny, size_t nz, uint64_t seed, int flip)
{
    size_t i;
    memset(v, 0, sizeof *v);
    v->nx = nx; v->ny = ny; v->nz = nz;
    v->data = (float *)malloc(nx * ny * nz * sizeof(float));
    for (i = 0; i < nx * ny * nz; i++) v->data[i] = (float)(tu_rng_next(&seed) % 7);
    v->spacing[0] = 0.75; v->spacing[1] = 1.25; v->spacing[2] = 3;
    v->origin[0] = -120.5; v->origin[1] = 33.25; v->origin[2] = 7;
    rot_dir(v->direction, 0.6, flip);
}
static void world(const sio_volume *v, double i, double j, double k, double *w)
{
    int r;
    for (r = 0; r < 3; r++) w[r] = v->origin[r] + v->direction[3 * r] * v->spacing[0] * i + v->direction[3 * r + 1] * v->spacing[1] * j + v->direction[3 * r + 2] * v->spacing[2] * k;
}
static void check_same_volume(const sio_volume *a, const sio_volume *b, double tol)
{
    size_t i; int c; double wa[3], wb[3];
    assert_int_equal(a->nx, b->nx); assert_int_equal(a->ny, b->ny); assert_int_equal(a->nz, b->nz);
    for (i = 0; i < a->nx * a->ny * a->nz; i++) assert_near(a->data[i], b->data[i], 0);
    for (c = 0; c < 3; c++) { assert_near(a->spacing[c], b->spacing[c], tol); assert_near(a->origin[c], b->origin[c], tol * 100); }
    for (c = 0; c < 9; c++) assert_near(a->direction[c], b->direction[c], tol);
    world(a, 3, 2, 1, wa); world(b, 3, 2, 1, wb);
    for (c = 0; c < 3; c++) assert_near(wa[c], wb[c], 1e-3);
}
static void free_vol_plain(sio_volume *v) { free(v->data); memset(v, 0, sizeof *v); }

static void test_nifti_roundtrip(void **state)
{
    static const int types[] = {2, 4, 16};
    int t, gz, flip;
    (void)state;
    for (flip = 0; flip < 2; flip++) for (t = 0; t < 3; t++) for (gz = 0; gz < 2; gz++) {
        sio_volume v, back; void *buf; size_t n, len; sio_error err;
        make_volume(&v, 7, 5, 4, 17 + (uint64_t)t, flip);
        if (types[t] != 2) v.data[3] = -5;
        if (types[t] == 16) v.data[4] = 0.125f;
        assert_int_equal(sio_write_nifti_mem(&buf, &n, &v, types[t], gz, &err), SIO_OK);
        assert_int_equal(sio_read_volume_mem(&back, buf, n, &err), SIO_OK);
        check_same_volume(&v, &back, 2e-6);
        sio_volume_free(&back);
        for (len = 0; len < n; len++) {   /* every prefix fails */
            unsigned char *cp = (unsigned char *)malloc(len + 1);
            memcpy(cp, buf, len);
            assert_int_not_equal(sio_read_volume_mem(&back, cp, len, &err), SIO_OK);
            assert_null(back.data);
            free(cp);
        }
        sio_free(buf);
        free_vol_plain(&v);
    }
    {   /* values that do not fit */
        sio_volume v; void *buf; size_t n; sio_error err;
        make_volume(&v, 3, 3, 3, 1, 0);
        v.data[5] = 0.5f;
        assert_int_equal(sio_write_nifti_mem(&buf, &n, &v, 2, 0, &err), SIO_ERR_RANGE);
        v.data[5] = 256;
        assert_int_equal(sio_write_nifti_mem(&buf, &n, &v, 2, 0, &err), SIO_ERR_RANGE);
        v.data[5] = 40000;
        assert_int_equal(sio_write_nifti_mem(&buf, &n, &v, 4, 0, &err), SIO_ERR_RANGE);
        v.data[5] = (float)NAN;
        assert_int_equal(sio_write_nifti_mem(&buf, &n, &v, 16, 0, &err), SIO_ERR_NONFINITE);
        v.data[5] = 1;
        assert_int_equal(sio_write_nifti_mem(&buf, &n, &v, 8, 0, &err), SIO_ERR_ARG);
        /* files: atomic write then read */
        assert_int_equal(sio_write_nifti_file(tu_tmp_path("test_io_vol.nii.gz"), &v, 2, 0, &err), SIO_OK);
        {
            sio_volume back; size_t zn; unsigned char *z = tu_read_file(tu_tmp_path("test_io_vol.nii.gz"), &zn);
            assert_non_null(z); assert_int_equal(z[0], 0x1f);   /* .gz name forces gzip */
            free(z);
            assert_int_equal(sio_read_volume_file(&back, tu_tmp_path("test_io_vol.nii.gz"), &err), SIO_OK);
            check_same_volume(&v, &back, 2e-6);
            sio_volume_free(&back);
        }
        remove(tu_tmp_path("test_io_vol.nii.gz"));
        free_vol_plain(&v);
    }
}

/* hand-built NIfTI-1 headers */
static void put_any(unsigned char *p, double x, int ty, int be)
{
    unsigned char q[8]; int k = sio__tsize[ty], i; uint64_t u = 0;
    switch (ty) {
    case SIO__I8: u = (uint64_t)(int64_t)x; break; case SIO__U8: u = (uint64_t)x; break;
    case SIO__I16: u = (uint64_t)(int64_t)x; break; case SIO__U16: u = (uint64_t)x; break;
    case SIO__I32: u = (uint64_t)(int64_t)x; break; case SIO__U32: u = (uint64_t)x; break;
    case SIO__I64: u = (uint64_t)(int64_t)x; break; case SIO__U64: u = (uint64_t)x; break;
    case SIO__F32: { float f = (float)x; uint32_t w; memcpy(&w, &f, 4); u = w; break; }
    default: memcpy(&u, &x, 8); break;
    }
    for (i = 0; i < k; i++) q[i] = (unsigned char)(u >> (8 * i));
    for (i = 0; i < k; i++) p[be ? k - 1 - i : i] = q[i];
}
typedef struct nii_spec { int dtype, ty, be, qcode, scode, ndim, dim4; double slope, inter, pix0, quat[3], qoff[3], srow[12]; } nii_spec;
static unsigned char *make_nii(const nii_spec *sp, size_t nx, size_t ny, size_t nz, const double *vals, size_t *len)
{
    size_t nvox = nx * ny * nz * (size_t)sp->dim4, i, sz = sio__tsize[sp->ty];
    unsigned char *b = (unsigned char *)calloc(352 + nvox * sz, 1);
    double pix[4]; pix[0] = sp->pix0; pix[1] = 0.5; pix[2] = 2; pix[3] = 4;
    put_any(b, 348, SIO__I32, sp->be);
    put_any(b + 40, sp->ndim, SIO__I16, sp->be); put_any(b + 42, (double)nx, SIO__I16, sp->be);
    put_any(b + 44, (double)ny, SIO__I16, sp->be); put_any(b + 46, (double)nz, SIO__I16, sp->be); put_any(b + 48, sp->dim4, SIO__I16, sp->be);
    put_any(b + 70, sp->dtype, SIO__I16, sp->be); put_any(b + 72, 8.0 * (double)sz, SIO__I16, sp->be);
    for (i = 0; i < 4; i++) put_any(b + 76 + 4 * i, pix[i], SIO__F32, sp->be);
    put_any(b + 108, 352, SIO__F32, sp->be);
    put_any(b + 112, sp->slope, SIO__F32, sp->be); put_any(b + 116, sp->inter, SIO__F32, sp->be);
    put_any(b + 252, sp->qcode, SIO__I16, sp->be); put_any(b + 254, sp->scode, SIO__I16, sp->be);
    for (i = 0; i < 3; i++) { put_any(b + 256 + 4 * i, sp->quat[i], SIO__F32, sp->be); put_any(b + 268 + 4 * i, sp->qoff[i], SIO__F32, sp->be); }
    for (i = 0; i < 12; i++) put_any(b + 280 + 4 * i, sp->srow[i], SIO__F32, sp->be);
    memcpy(b + 344, "n+1", 4);
    for (i = 0; i < nvox; i++) put_any(b + 352 + i * sz, vals[i % (nx * ny * nz)] + (i >= nx * ny * nz ? 1 : 0), sp->ty, sp->be);
    *len = 352 + nvox * sz;
    return b;
}
static void test_nifti_variants(void **state)
{
    static const int codes[] = {2, 4, 8, 16, 64, 256, 512, 768, 1024, 1280};
    static const int tys[] = {SIO__U8, SIO__I16, SIO__I32, SIO__F32, SIO__F64, SIO__I8, SIO__U16, SIO__U32, SIO__I64, SIO__U64};
    double vals[24]; size_t i; int t, be;
    (void)state;
    for (i = 0; i < 24; i++) vals[i] = (double)((i * 5) % 11);
    for (t = 0; t < 10; t++) for (be = 0; be < 2; be++) {
        nii_spec sp; unsigned char *b; size_t n; sio_volume v; sio_error err;
        memset(&sp, 0, sizeof sp);
        sp.dtype = codes[t]; sp.ty = tys[t]; sp.be = be; sp.ndim = 3; sp.dim4 = 1; sp.pix0 = 1;
        sp.slope = t % 2 ? 2 : 0; sp.inter = t % 2 ? -1 : 0;   /* slope 0 = unscaled */
        b = make_nii(&sp, 4, 3, 2, vals, &n);
        assert_int_equal(sio_read_volume_mem(&v, b, n, &err), SIO_OK);
        assert_int_equal(v.nx, 4); assert_int_equal(v.ny, 3); assert_int_equal(v.nz, 2);
        for (i = 0; i < 24; i++) assert_near(v.data[i], t % 2 ? 2 * vals[i] - 1 : vals[i], 0);
        assert_near(v.spacing[0], 0.5, 0); assert_near(v.spacing[1], 2, 0); assert_near(v.spacing[2], 4, 0);
        sio_volume_free(&v);
        free(b);
    }
    {   /* qform: 90 degrees about z (d = sin 45), qfac -1, offset */
        nii_spec sp; unsigned char *b; size_t n; sio_volume v; sio_error err; double w[3];
        memset(&sp, 0, sizeof sp);
        sp.dtype = 2; sp.ty = SIO__U8; sp.ndim = 4; sp.dim4 = 2; sp.pix0 = -1; sp.slope = 1; sp.qcode = 1;
        sp.quat[2] = sqrt(0.5); sp.qoff[0] = 10; sp.qoff[1] = -20; sp.qoff[2] = 30;
        b = make_nii(&sp, 4, 3, 2, vals, &n);
        assert_int_equal(sio_read_volume_mem(&v, b, n, &err), SIO_OK);
        for (i = 0; i < 24; i++) assert_near(v.data[i], vals[i], 0);   /* first of the two volumes */
        world(&v, 1, 1, 1, w);
        /* R = rot_z(90): i axis -> +y, j axis -> -x; qfac -1 flips k: -z. spacing 0.5, 2, 4 */
        assert_near(w[0], WS * (10 - 2), 1e-5); assert_near(w[1], WS * (-20 + 0.5), 1e-5); assert_near(w[2], 30 - 4, 1e-5);
        sio_volume_free(&v);
        free(b);
        /* sform wins over qform */
        sp.scode = 2;
        { double sr[12] = {0, -3, 0, 1, 2, 0, 0, 2, 0, 0, 1.5, 3}; memcpy(sp.srow, sr, sizeof sr); }
        b = make_nii(&sp, 4, 3, 2, vals, &n);
        assert_int_equal(sio_read_volume_mem(&v, b, n, &err), SIO_OK);
        world(&v, 1, 2, 3, w);
        assert_near(w[0], WS * (1 - 6), 1e-5); assert_near(w[1], WS * (2 + 2), 1e-5); assert_near(w[2], 3 + 4.5, 1e-5);
        assert_near(v.spacing[0], 2, 1e-6); assert_near(v.spacing[1], 3, 1e-6); assert_near(v.spacing[2], 1.5, 1e-6);
        sio_volume_free(&v);
        free(b);
    }
}

static void test_nifti_malformed(void **state)
{
    nii_spec sp; unsigned char *b; size_t n; sio_volume v; sio_error err; double vals[24] = {0};
    (void)state;
    memset(&sp, 0, sizeof sp);
    sp.dtype = 16; sp.ty = SIO__F32; sp.ndim = 3; sp.dim4 = 1; sp.pix0 = 1; sp.slope = 1;
    b = make_nii(&sp, 4, 3, 2, vals, &n);
    assert_int_equal(sio_read_volume_mem(&v, b, n, &err), SIO_OK); sio_volume_free(&v);
    assert_int_equal(sio_read_volume_mem(&v, b, n - 1, &err), SIO_ERR_TRUNCATED);
    assert_non_null(strstr(err.msg, "byte "));
    put_any(b + 352 + 4 * 7, NAN, SIO__F32, 0);
    assert_int_equal(sio_read_volume_mem(&v, b, n, &err), SIO_ERR_NONFINITE);
    assert_non_null(strstr(err.msg, "byte 380"));
    put_any(b + 70, 128, SIO__I16, 0);
    assert_int_equal(sio_read_volume_mem(&v, b, n, &err), SIO_ERR_UNSUPPORTED);
    assert_non_null(strstr(err.msg, "byte 70"));
    put_any(b + 70, 16, SIO__I16, 0); put_any(b + 72, 8, SIO__I16, 0);
    assert_int_equal(sio_read_volume_mem(&v, b, n, &err), SIO_ERR_MALFORMED);
    put_any(b + 72, 32, SIO__I16, 0); put_any(b + 42, 0, SIO__I16, 0);
    assert_int_equal(sio_read_volume_mem(&v, b, n, &err), SIO_ERR_MALFORMED);
    put_any(b + 42, 30000, SIO__I16, 0); put_any(b + 44, 30000, SIO__I16, 0);   /* hostile sizes */
    assert_int_equal(sio_read_volume_mem(&v, b, n, &err), SIO_ERR_LIMIT);
    put_any(b + 42, 300, SIO__I16, 0); put_any(b + 44, 300, SIO__I16, 0);
    assert_int_equal(sio_read_volume_mem(&v, b, n, &err), SIO_ERR_TRUNCATED);
    put_any(b + 42, 4, SIO__I16, 0); put_any(b + 44, 3, SIO__I16, 0);
    put_any(b + 108, 1e9, SIO__F32, 0);
    assert_int_equal(sio_read_volume_mem(&v, b, n, &err), SIO_ERR_TRUNCATED);
    put_any(b + 108, 352, SIO__F32, 0);
    memcpy(b + 344, "n+2", 4);
    assert_int_equal(sio_read_volume_mem(&v, b, n, &err), SIO_ERR_MALFORMED);
    memcpy(b + 344, "n+1", 4);
    put_any(b, 349, SIO__I32, 0);
    assert_int_equal(sio_read_volume_mem(&v, b, n, &err), SIO_ERR_FORMAT);
    free(b);
    assert_int_equal(sio_read_volume_mem(&v, "garbage", 7, &err), SIO_ERR_FORMAT);
}

/* zlib stream built from our gzip output: 78 01 + raw deflate + Adler-32 (computed here) */
static unsigned char *to_zlib(const void *gz, size_t gn, const unsigned char *plain, size_t pn, size_t *zn)
{
    unsigned char *z = (unsigned char *)malloc(gn); uint32_t a = 1, b = 0; size_t i;
    for (i = 0; i < pn; i++) { a = (a + plain[i]) % 65521u; b = (b + a) % 65521u; }
    z[0] = 0x78; z[1] = 0x01;
    memcpy(z + 2, (const unsigned char *)gz + 10, gn - 18);
    i = gn - 16;
    z[i] = (unsigned char)(b >> 8); z[i + 1] = (unsigned char)b; z[i + 2] = (unsigned char)(a >> 8); z[i + 3] = (unsigned char)a;
    *zn = gn - 12;
    return z;
}
static void test_metaimage(void **state)
{
    /* 3x2x2 MET_SHORT big-endian, TransformMatrix = axis vectors, LPS */
    char hdr[1024]; unsigned char buf[2048]; size_t hn, n, i; sio_volume v; sio_error err; double w[3];
    short vals[12]; unsigned char raw[24];
    (void)state;
    for (i = 0; i < 12; i++) { vals[i] = (short)(i * 100 - 300); raw[2 * i] = (unsigned char)((unsigned short)vals[i] >> 8); raw[2 * i + 1] = (unsigned char)vals[i]; }
    hn = (size_t)snprintf(hdr, sizeof hdr,
        "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = True\nCompressedData = False\n"
        "TransformMatrix = 0 1 0 -1 0 0 0 0 1\nOffset = 10 20 30\nCenterOfRotation = 0 0 0\nAnatomicalOrientation = RAI\n"
        "ElementSpacing = 0.5 2 3\nDimSize = 3 2 2\nElementType = MET_SHORT\nElementDataFile = LOCAL\n");
    memcpy(buf, hdr, hn); memcpy(buf + hn, raw, 24); n = hn + 24;
    assert_int_equal(sio_read_volume_mem(&v, buf, n, &err), SIO_OK);
    assert_int_equal(v.nx, 3); assert_int_equal(v.nz, 2);
    for (i = 0; i < 12; i++) assert_near(v.data[i], vals[i], 0);
    /* LPS: index (1,1,1) -> (10,20,30) + 0.5*(0,1,0) + 2*(-1,0,0) + 3*(0,0,1) = (8, 20.5, 33); RAS negates x, y */
    world(&v, 1, 1, 1, w);
    assert_near(w[0], WS * -8, 1e-9); assert_near(w[1], WS * -20.5, 1e-9); assert_near(w[2], 33, 1e-9);
    sio_volume_free(&v);
    for (i = 0; i < n; i++) {   /* prefixes fail */
        unsigned char *cp = (unsigned char *)malloc(i + 1); memcpy(cp, buf, i);
        assert_int_not_equal(sio_read_volume_mem(&v, cp, i, &err), SIO_OK);
        free(cp);
    }
    /* compressed (zlib), little endian uchar, detached .mhd + .zraw and .raw */
    {
        unsigned char plain[60]; void *gz; size_t gn, zn; unsigned char *z; FILE *f;
        for (i = 0; i < 60; i++) plain[i] = (unsigned char)(i % 3 == 0);
        assert_int_equal(sio_gzip_mem(&gz, &gn, plain, 60, &err), SIO_OK);
        z = to_zlib(gz, gn, plain, 60, &zn);
        hn = (size_t)snprintf(hdr, sizeof hdr, "ObjectType = Image\nNDims = 3\nDimSize = 5 4 3\nElementType = MET_UCHAR\nCompressedData = True\nCompressedDataSize = %lu\nElementDataFile = LOCAL\n", (unsigned long)zn);
        memcpy(buf, hdr, hn); memcpy(buf + hn, z, zn);
        assert_int_equal(sio_read_volume_mem(&v, buf, hn + zn, &err), SIO_OK);
        for (i = 0; i < 60; i++) assert_near(v.data[i], plain[i], 0);
        sio_volume_free(&v);
        assert_int_not_equal(sio_read_volume_mem(&v, buf, hn + zn - 3, &err), SIO_OK);
        f = fopen(tu_tmp_path("test_io_v.zraw"), "wb"); fwrite(z, 1, zn, f); fclose(f);
        f = fopen(tu_tmp_path("test_io_v.raw"), "wb"); fwrite(plain, 1, 60, f); fclose(f);
        f = fopen(tu_tmp_path("test_io_v.mhd"), "wb");
        fprintf(f, "ObjectType = Image\nNDims = 3\nDimSize = 5 4 3\nElementSpacing = 1 1 2.5\nElementType = MET_UCHAR\nCompressedData = True\nElementDataFile = test_io_v.zraw\n");
        fclose(f);
        assert_int_equal(sio_read_volume_file(&v, tu_tmp_path("test_io_v.mhd"), &err), SIO_OK);
        for (i = 0; i < 60; i++) assert_near(v.data[i], plain[i], 0);
        assert_near(v.spacing[2], 2.5, 0);
        sio_volume_free(&v);
        f = fopen(tu_tmp_path("test_io_v.mhd"), "wb");
        fprintf(f, "ObjectType = Image\nNDims = 3\nDimSize = 5 4 3\nElementType = MET_UCHAR\nElementDataFile = test_io_v.raw\n");
        fclose(f);
        assert_int_equal(sio_read_volume_file(&v, tu_tmp_path("test_io_v.mhd"), &err), SIO_OK);
        for (i = 0; i < 60; i++) assert_near(v.data[i], plain[i], 0);
        sio_volume_free(&v);
        assert_int_equal(sio_read_volume_mem(&v, hdr, 10, &err), SIO_ERR_TRUNCATED);
        {   /* detached data through the memory entry point is refused clearly */
            unsigned char *m = tu_read_file(tu_tmp_path("test_io_v.mhd"), &n);
            assert_int_equal(sio_read_volume_mem(&v, m, n, &err), SIO_ERR_UNSUPPORTED);
            free(m);
        }
        {   /* hostile: 2^28 doubles announced with a few compressed bytes, refused before allocating */
            const char *hh = "ObjectType = Image\nNDims = 3\nDimSize = 512 512 1024\nElementType = MET_DOUBLE\nCompressedData = True\nElementDataFile = LOCAL\n";
            hn = strlen(hh); memcpy(buf, hh, hn); memcpy(buf + hn, z, zn);
            tu_fail_after(-1);
            assert_int_equal(sio_read_volume_mem(&v, buf, hn + zn, &err), SIO_ERR_TRUNCATED);
            assert_int_equal(tu_alloc_count, 0);
            assert_non_null(strstr(err.msg, "byte "));
        }
        assert_int_not_equal(sio_read_volume_file(&v, "build", &err), SIO_OK);   /* a directory */
        remove(tu_tmp_path("test_io_v.zraw")); remove(tu_tmp_path("test_io_v.raw")); remove(tu_tmp_path("test_io_v.mhd"));
        free(z); sio_free(gz);
    }
    {   /* malformed */
        static const char *const bad[] = {
            "ObjectType = Image\nNDims = 3\nDimSize = 3 2\n2\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n",
            "ObjectType = Image\nNDims = 3\nDimSize = 3 2 2\nElementType = MET_RGB\nElementDataFile = LOCAL\n",
            "ObjectType = Image\nNDims = 3\nDimSize = 3 2 2\nElementType = MET_UCHAR\nElementDataFile = LOCAL\nabc",
            "ObjectType = Image\nNDims = 3\nDimSize = 3 -2 2\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n",
        };
        static const sio_result want[] = {SIO_ERR_MALFORMED, SIO_ERR_UNSUPPORTED, SIO_ERR_TRUNCATED, SIO_ERR_MALFORMED};
        static const size_t lines[] = {4, 4, 0, 3};
        for (i = 0; i < 4; i++) {
            sio_result r = sio_read_volume_mem(&v, bad[i], strlen(bad[i]), &err);
            if (r != want[i]) print_error("mha case %lu: %d %s\n", (unsigned long)i, (int)r, err.msg);
            assert_int_equal(r, want[i]);
            if (lines[i]) { char l[32]; snprintf(l, sizeof l, "line %lu", (unsigned long)lines[i]); assert_non_null(strstr(err.msg, l)); }
        }
    }
}

static void test_nrrd(void **state)
{
    char hdr[1024]; unsigned char buf[4096]; size_t hn, i; sio_volume v; sio_error err; double w[3];
    float vals[24];
    (void)state;
    for (i = 0; i < 24; i++) vals[i] = (float)i * 0.5f - 3;
    /* raw float little endian, LPS directions (not axis aligned) */
    hn = (size_t)snprintf(hdr, sizeof hdr,
        "NRRD0004\n# Complete NRRD file format specification at:\ntype: float\ndimension: 3\nspace: left-posterior-superior\n"
        "sizes: 4 3 2\nspace directions: (0,0.5,0) (-2,0,0) (0,0,3)\nkinds: domain domain domain\nendian: little\n"
        "encoding: raw\nspace origin: (1,2,3)\nmy key:=my value\n\n");
    memcpy(buf, hdr, hn); memcpy(buf + hn, vals, sizeof vals);   /* little-endian host */
    assert_int_equal(sio_read_volume_mem(&v, buf, hn + sizeof vals, &err), SIO_OK);
    for (i = 0; i < 24; i++) assert_near(v.data[i], vals[i], 0);
    world(&v, 1, 1, 1, w);   /* LPS (1,2,3)+(0,.5,0)+(-2,0,0)+(0,0,3) = (-1, 2.5, 6) -> RAS (1, -2.5, 6) */
    assert_near(w[0], WS * 1, 1e-9); assert_near(w[1], WS * -2.5, 1e-9); assert_near(w[2], 6, 1e-9);
    assert_near(v.spacing[0], 0.5, 1e-12); assert_near(v.spacing[1], 2, 1e-12);
    sio_volume_free(&v);
    for (i = 0; i < hn + sizeof vals; i++) {
        unsigned char *cp = (unsigned char *)malloc(i + 1); memcpy(cp, buf, i);
        assert_int_not_equal(sio_read_volume_mem(&v, cp, i, &err), SIO_OK);
        free(cp);
    }
    /* gzip, RAS space kept; ascii encoding; detached */
    {
        void *gz; size_t gn; FILE *f;
        unsigned char be[48];
        for (i = 0; i < 24; i++) { short s = (short)(i * 3 - 7); be[2 * i] = (unsigned char)((unsigned short)s >> 8); be[2 * i + 1] = (unsigned char)s; }
        assert_int_equal(sio_gzip_mem(&gz, &gn, be, 48, &err), SIO_OK);
        hn = (size_t)snprintf(hdr, sizeof hdr, "NRRD0005\ntype: short\ndimension: 3\nspace: RAS\nsizes: 4 3 2\nspace directions: (2,0,0) (0,2,0) (0,0,2)\nendian: big\nencoding: gzip\nspace origin: (-5,-6,-7)\n\n");
        memcpy(buf, hdr, hn); memcpy(buf + hn, gz, gn);
        assert_int_equal(sio_read_volume_mem(&v, buf, hn + gn, &err), SIO_OK);
        for (i = 0; i < 24; i++) assert_near(v.data[i], (double)(i * 3) - 7, 0);
        assert_near(v.origin[0], WS * -5, 0); assert_near(v.spacing[2], 2, 0);
        sio_volume_free(&v);
        assert_int_not_equal(sio_read_volume_mem(&v, buf, hn + gn - 1, &err), SIO_OK);
        f = fopen(tu_tmp_path("test_io_n.raw.gz"), "wb"); fwrite(gz, 1, gn, f); fclose(f);
        f = fopen(tu_tmp_path("test_io_n.nhdr"), "wb");
        fprintf(f, "NRRD0004\ntype: int16\ndimension: 3\nsizes: 4 3 2\nspacings: 1 1 5\nendian: big\nencoding: gz\ndata file: test_io_n.raw.gz\n\n");
        fclose(f);
        assert_int_equal(sio_read_volume_file(&v, tu_tmp_path("test_io_n.nhdr"), &err), SIO_OK);
        for (i = 0; i < 24; i++) assert_near(v.data[i], (double)(i * 3) - 7, 0);
        assert_near(v.spacing[2], 5, 0);
        sio_volume_free(&v);
        remove(tu_tmp_path("test_io_n.raw.gz")); remove(tu_tmp_path("test_io_n.nhdr"));
        sio_free(gz);
        hn = (size_t)snprintf(hdr, sizeof hdr, "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 1\nencoding: ascii\n\n1 2\n3 4\n");
        assert_int_equal(sio_read_volume_mem(&v, hdr, hn, &err), SIO_OK);
        assert_near(v.data[3], 4, 0);
        sio_volume_free(&v);
    }
    {
        static const char *const bad[] = {
            "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 1\n\n1234",
            "NRRD0004\ntype: quaternion\ndimension: 3\nsizes: 2 2 1\nencoding: raw\n\n1234",
            "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 1\nencoding: raw\n\n123",
            "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 1\nencoding: raw\nspace directions: (1,0,0) (0,0,0) (0,0,1)\n\n1234",
            "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 1\nencoding: raw\n",
        };
        static const sio_result want[] = {SIO_ERR_MALFORMED, SIO_ERR_UNSUPPORTED, SIO_ERR_TRUNCATED, SIO_ERR_MALFORMED, SIO_ERR_TRUNCATED};
        for (i = 0; i < 5; i++) {
            sio_result r = sio_read_volume_mem(&v, bad[i], strlen(bad[i]), &err);
            if (r != want[i]) print_error("nrrd case %lu: %d %s\n", (unsigned long)i, (int)r, err.msg);
            assert_int_equal(r, want[i]);
            assert_true(strlen(err.msg) > 5);
        }
    }
}

static void test_volume_alloc_failure(void **state)
{
    sio_volume v, back; void *buf; size_t n; sio_error err; long i; sio_result r; int gz;
    (void)state;
    make_volume(&v, 9, 8, 7, 3, 0);
    for (gz = 0; gz < 2; gz++) {
        for (i = 0;; i++) {
            tu_fail_after(i);
            r = sio_write_nifti_mem(&buf, &n, &v, 2, gz, &err);
            if (r == SIO_OK) break;
            assert_int_equal(r, SIO_ERR_NOMEM);
        }
        for (i = 0;; i++) {
            tu_fail_after(i);
            r = sio_read_volume_mem(&back, buf, n, &err);
            if (r == SIO_OK) break;
            assert_int_equal(r, SIO_ERR_NOMEM);
            assert_null(back.data);
        }
        tu_fail_off();
        check_same_volume(&v, &back, 2e-6);
        sio_volume_free(&back);
        sio_free(buf);
    }
    free_vol_plain(&v);
}

static void test_real_volumes(void **state)
{
    size_t f, i; int found = 0;
    static const char *const organs[] = {"liver", "spleen", "kidney_left", "kidney_right", "adrenal_gland_left", "adrenal_gland_right", "vertebrae_L1", "vertebrae_L2", "vertebrae_T12"};
    (void)state;
    for (f = 0; f < 40; f++) {
        char rel[80], *p; sio_volume v; sio_error err; size_t fg = 0;
        snprintf(rel, sizeof rel, "adrenal/adrenal_train_%04lu.nii.gz", (unsigned long)f);
        if (!(p = tu_data_path(rel))) continue;
        found = 1;
        assert_int_equal(sio_read_volume_file(&v, p, &err), SIO_OK);
        assert_int_equal(v.nx, 64); assert_int_equal(v.ny, 64); assert_int_equal(v.nz, 64);
        for (i = 0; i < 3; i++) assert_near(v.spacing[i], 1, 1e-6);
        for (i = 0; i < 64 * 64 * 64; i++) { assert_true(v.data[i] == 0 || v.data[i] == 1); fg += v.data[i] != 0; }
        assert_true(fg > 50);
        sio_volume_free(&v); free(p);
    }
    for (f = 0; f < 9; f++) {
        char rel[80], *p; sio_volume v; sio_error err; size_t fg = 0;
        snprintf(rel, sizeof rel, "totalseg/%s.nii.gz", organs[f]);
        if (!(p = tu_data_path(rel))) continue;
        found = 1;
        assert_int_equal(sio_read_volume_file(&v, p, &err), SIO_OK);
        assert_int_equal(v.nx, 122); assert_int_equal(v.ny, 101); assert_int_equal(v.nz, 30);
        for (i = 0; i < 3; i++) assert_near(v.spacing[i], 3, 1e-4);
        assert_true(fabs(v.origin[0]) + fabs(v.origin[1]) + fabs(v.origin[2]) > 1);
        for (i = 0; i < v.nx * v.ny * v.nz; i++) fg += v.data[i] != 0;
        assert_true(fg > 10);
        sio_volume_free(&v); free(p);
    }
    if (!found) skip();
}

/* The statismo femur volume was voxelised from the mesh in the mesh's coordinates: the
   world box of the foreground voxels must match the mesh's bounding box within a few mm. */
static void test_femur_world_convention(void **state)
{
    char *pv = tu_data_path("statismo/femur_volumes/VSD001_femur.nii.gz");
    char *pm = tu_data_path("statismo/femur_meshes/VSD001_femur.vtk");
    sio_volume v; sio_mesh m; sio_error err; size_t i, j, k; int c;
    double lo[3] = {1e300, 1e300, 1e300}, hi[3] = {-1e300, -1e300, -1e300}, mlo[3] = {1e300, 1e300, 1e300}, mhi[3] = {-1e300, -1e300, -1e300};
    (void)state;
    if (!pv || !pm) { free(pv); free(pm); skip(); return; }
    assert_int_equal(sio_read_volume_file(&v, pv, &err), SIO_OK);
    assert_int_equal(sio_read_mesh_file(&m, pm, &err), SIO_OK);
    for (k = 0; k < v.nz; k++) for (j = 0; j < v.ny; j++) for (i = 0; i < v.nx; i++) {
        if (v.data[(k * v.ny + j) * v.nx + i] == 0) continue;
        {
            double w[3]; world(&v, (double)i, (double)j, (double)k, w);
            for (c = 0; c < 3; c++) { if (w[c] < lo[c]) lo[c] = w[c]; if (w[c] > hi[c]) hi[c] = w[c]; }
        }
    }
    for (i = 0; i < m.nv; i++) for (c = 0; c < 3; c++) { if (m.v[3 * i + c] < mlo[c]) mlo[c] = m.v[3 * i + c]; if (m.v[3 * i + c] > mhi[c]) mhi[c] = m.v[3 * i + c]; }
    for (c = 0; c < 3; c++) {   /* the meshes are in RAS, the frame NIfTI stores */
        double a = c < 2 && WS < 0 ? -mhi[c] : mlo[c], b = c < 2 && WS < 0 ? -mlo[c] : mhi[c];
        assert_near(lo[c], a, 3.0);
        assert_near(hi[c], b, 3.0);
    }
    sio_volume_free(&v); sio_mesh_free(&m); free(pv); free(pm);
}

/* the project's one table (docs/conventions.md): number and leading sentence */
static const char *sio_str(int r) { return sio_result_string((sio_result)r); }
static void test_result_codes(void **state)
{
    static const tu_code t[] = {
        {SIO_OK, 0, "success"}, {SIO_ERR_ARG, -1, "invalid argument"}, {SIO_ERR_NOMEM, -2, "out of memory"},
        {SIO_ERR_NONFINITE, -3, "input contains NaN or infinity"}, {SIO_ERR_CAPACITY, -10, "output buffer too small"},
        {SIO_ERR_RANGE, -13, "value out of range"}, {SIO_ERR_LIMIT, -14, "count above the configured limit"},
        {SIO_ERR_MALFORMED, -16, "malformed data"}, {SIO_ERR_TRUNCATED, -17, "truncated data"},
        {SIO_ERR_CHECKSUM, -18, "checksum mismatch"}, {SIO_ERR_UNSUPPORTED, -20, "unsupported feature"},
        {SIO_ERR_FORMAT, -21, "unrecognised format"}, {SIO_ERR_IO, -22, "input/output error"}};
    (void)state;
    tu_check_codes(t, sizeof t / sizeof t[0], sio_str, "unknown sio_result");
}

/* The _ex calls: every block comes from the user's allocator and goes back to it (the count
   returns to 0), the mesh / volume keep a copy so their _free needs nothing, and a failing
   user allocator gives NOMEM without leaks. */
static long ua_live = 0, ua_calls = 0, ua_fail_at = -1;
static void *ua_alloc(size_t n, void *u)
{
    assert_true(u == (void *)&ua_live);
    if (ua_fail_at >= 0 && ua_calls++ == ua_fail_at) return NULL;
    ua_live++;
    return test_malloc(n);
}
static void ua_free(void *p, void *u) { assert_true(u == (void *)&ua_live); ua_live--; test_free(p); }
static void test_allocator_ex(void **state)
{
    sio_allocator al = {ua_alloc, ua_free, &ua_live};
    sio_mesh m, back; sio_volume v, vb; void *buf; size_t n; sio_error err; long k; sio_result r;
    (void)state;
    make_mesh(&m, 30, 40, 77, 1);
    assert_int_equal(sio_write_mesh_mem_ex(&buf, &n, &m, SIO_VTK, &err, &al), SIO_OK);
    assert_true(ua_live == 1);
    assert_int_equal(sio_read_mesh_mem_ex(&back, buf, n, SIO_AUTO, &err, &al), SIO_OK);
    assert_true(back.alloc.alloc == ua_alloc && back.alloc.user == (void *)&ua_live);
    assert_true(ua_live >= 3);   /* the buffer, points, triangles (and scalars) */
    check_same(&m, &back, SIO_VTK);
    sio_mesh_free(&back);
    sio_free_ex(buf, &al);
    assert_true(ua_live == 0);
    for (k = 0;; k++) {   /* the user's allocator failing at each call in turn */
        ua_fail_at = k; ua_calls = 0;
        r = sio_write_mesh_mem_ex(&buf, &n, &m, SIO_PLY, &err, &al);
        if (r == SIO_OK) r = sio_read_mesh_mem_ex(&back, buf, n, SIO_AUTO, &err, &al);
        else buf = NULL;
        ua_fail_at = -1;
        if (r == SIO_OK) { sio_mesh_free(&back); sio_free_ex(buf, &al); assert_true(ua_live == 0); break; }
        assert_int_equal(r, SIO_ERR_NOMEM);
        if (buf) sio_free_ex(buf, &al);
        assert_true(ua_live == 0);
    }
    assert_true(k >= 3);
    free_plain(&m);
    make_volume(&v, 9, 8, 7, 3, 0);
    assert_int_equal(sio_write_nifti_mem_ex(&buf, &n, &v, 2, 1, &err, &al), SIO_OK);
    assert_int_equal(sio_read_volume_mem_ex(&vb, buf, n, &err, &al), SIO_OK);
    assert_true(vb.alloc.alloc == ua_alloc);
    check_same_volume(&v, &vb, 2e-6);
    sio_volume_free(&vb); sio_free_ex(buf, &al);
    assert_true(ua_live == 0);
    assert_int_equal(sio_write_nifti_file_ex(tu_tmp_path("test_io_ex.nii.gz"), &v, 2, 1, &err, &al), SIO_OK);
    assert_int_equal(sio_read_volume_file_ex(&vb, tu_tmp_path("test_io_ex.nii.gz"), &err, &al), SIO_OK);
    check_same_volume(&v, &vb, 2e-6);
    sio_volume_free(&vb);
    remove(tu_tmp_path("test_io_ex.nii.gz"));
    assert_int_equal(sio_gzip_mem_ex(&buf, &n, v.data, 9 * 8 * 7 * sizeof(float), &err, &al), SIO_OK);
    sio_free_ex(buf, &al);
    assert_true(ua_live == 0);
    free_vol_plain(&v);
    make_mesh(&m, 12, 10, 5, 0);
    assert_int_equal(sio_write_mesh_file_ex(tu_tmp_path("test_io_ex.off"), &m, SIO_AUTO, &err, &al), SIO_OK);
    assert_int_equal(sio_read_mesh_file_ex(&back, tu_tmp_path("test_io_ex.off"), &err, &al), SIO_OK);
    check_same(&m, &back, SIO_OFF);
    sio_mesh_free(&back);
    remove(tu_tmp_path("test_io_ex.off"));
    assert_true(ua_live == 0);
    free_plain(&m);
    memset(&back, 0, sizeof back);   /* a zeroed mesh frees with the default allocator */
    sio_mesh_free(&back);
}

/* sio_read_points_mem / _file (0.3.0) against sio_read_mesh_mem on the same bytes: the same code
   and message for every prefix of every format and for byte mutations of a binary VTK, the same
   points when they succeed; CAPACITY; the reader's buffer reused across files; failing
   allocations free everything. */
static void points_same_as_mesh(const unsigned char *s, size_t len, sio_format f)
{
    sio_mesh back; sio_error e1, e2; sio_real pts[3 * 64]; size_t nv = 12345; sio_result r1, r2;
    unsigned char *cp = (unsigned char *)malloc(len + 1);   /* exact size: ASan sees overreads */
    if (len) memcpy(cp, s, len);
    r1 = sio_read_mesh_mem(&back, len ? cp : NULL, len, f, &e1);
    r2 = sio_read_points_mem(pts, 64, &nv, len ? cp : NULL, len, f, &e2);
    if (r1 != r2 || strcmp(e1.msg, e2.msg) != 0)
        print_error("%s, %lu bytes: mesh %d '%s', points %d '%s'\n", fmt_names[f], (unsigned long)len, (int)r1, e1.msg, (int)r2, e2.msg);
    assert_int_equal(r1, r2);
    assert_string_equal(e1.msg, e2.msg);
    assert_int_equal(e1.line, e2.line); assert_int_equal(e1.offset, e2.offset);
    if (r1 == SIO_OK) {
        assert_int_equal(nv, back.nv);
        if (nv) assert_memory_equal(pts, back.v, 3 * nv * sizeof(sio_real));
        sio_mesh_free(&back);
    } else {
        assert_int_equal(nv, 0);
    }
    free(cp);
}
static void test_points_reader(void **state)
{
    size_t k, len, i;
    sio_error err;
    (void)state;
    for (k = 0; k < NFMT; k++) {
        int sc;
        for (sc = 0; sc < 2; sc++) {
            sio_mesh m; void *buf; size_t n, nv; sio_format f = all_fmts[k]; sio_real pts[3 * 64];
            if (sc && f != SIO_VTK && f != SIO_VTK_ASCII) continue;
            make_mesh(&m, 9, 14, 500 + k, sc);
            assert_int_equal(sio_write_mesh_mem(&buf, &n, &m, f, &err), SIO_OK);
            for (len = 0; len <= n; len++) points_same_as_mesh((const unsigned char *)buf, len, f);
            points_same_as_mesh((const unsigned char *)buf, n, SIO_AUTO);
            if (f == SIO_VTK) {   /* every byte replaced by a few values */
                static const unsigned char repl[] = {0, 0xFF, '9', ' ', '\n', 0x7F};
                unsigned char *mu = (unsigned char *)malloc(n);
                for (i = 0; i < n; i++) {
                    size_t j;
                    for (j = 0; j < sizeof repl; j++) {
                        memcpy(mu, buf, n);
                        mu[i] = repl[j];
                        points_same_as_mesh(mu, n, SIO_VTK);
                    }
                }
                free(mu);
            }
            /* too small: CAPACITY and the count (v NULL with cap 0 too) */
            assert_int_equal(sio_read_points_mem(pts, 8, &nv, buf, n, f, &err), SIO_ERR_CAPACITY);
            assert_int_equal(nv, 9);
            assert_int_equal(sio_read_points_mem(NULL, 0, &nv, buf, n, f, &err), SIO_ERR_CAPACITY);
            assert_int_equal(nv, 9);
            assert_int_equal(sio_read_points_mem(pts, 9, &nv, buf, n, f, &err), SIO_OK);
            assert_int_equal(nv, 9);
            assert_int_equal(sio_read_points_mem(NULL, 9, &nv, buf, n, f, &err), SIO_ERR_ARG);
            assert_int_equal(sio_read_points_mem(pts, 9, NULL, buf, n, f, &err), SIO_ERR_ARG);
            sio_free(buf);
            free_plain(&m);
        }
    }
    {   /* files of different sizes and formats through one reader */
        static const sio_format ff[] = {SIO_VTK, SIO_PLY, SIO_VTK_ASCII, SIO_VTK, SIO_OFF};
        static const size_t nvs[] = {30, 50, 10, 40, 20};
        sio_reader rd; sio_real pts[3 * 50]; size_t nv, f; long it;
        memset(&rd, 0, sizeof rd);
        for (f = 0; f < 5; f++) {
            sio_mesh m, back; char name[32];
            snprintf(name, sizeof name, "test_io_pts%lu.%s", (unsigned long)f, ff[f] == SIO_PLY ? "ply" : ff[f] == SIO_OFF ? "off" : "vtk");
            make_mesh(&m, nvs[f], 20, 600 + f, f == 3);
            assert_int_equal(sio_write_mesh_file(tu_tmp_path(name), &m, ff[f], &err), SIO_OK);
            assert_int_equal(sio_read_mesh_file(&back, tu_tmp_path(name), &err), SIO_OK);
            assert_int_equal(sio_read_points_file(&rd, tu_tmp_path(name), pts, 50, &nv, &err), SIO_OK);
            assert_int_equal(nv, nvs[f]);
            assert_memory_equal(pts, back.v, 3 * nv * sizeof(sio_real));
            assert_int_equal(sio_read_points_file(NULL, tu_tmp_path(name), pts, 50, &nv, &err), SIO_OK);   /* no reader */
            assert_memory_equal(pts, back.v, 3 * nv * sizeof(sio_real));
            assert_int_equal(sio_read_points_file(&rd, tu_tmp_path(name), pts, nvs[f] - 1, &nv, &err), SIO_ERR_CAPACITY);
            assert_int_equal(nv, nvs[f]);
            for (it = 0;; it++) {   /* a fresh reader (its buffer) and the cells' scratch failing in turn */
                sio_reader r2; sio_result r;
                memset(&r2, 0, sizeof r2);
                tu_fail_after(it);
                r = sio_read_points_file(&r2, tu_tmp_path(name), pts, 50, &nv, &err);
                tu_fail_off();
                sio_reader_free(&r2);
                if (r == SIO_OK) break;
                assert_int_equal(r, SIO_ERR_NOMEM);
                assert_int_equal(nv, 0);
            }
            assert_true(it > 0);
            assert_memory_equal(pts, back.v, 3 * nv * sizeof(sio_real));
            sio_mesh_free(&back);
            free_plain(&m);
        }
        assert_true(rd.buf != NULL && rd.cap > 0);
        assert_int_equal(sio_read_points_file(&rd, tu_tmp_path("test_io_pts_missing.vtk"), pts, 50, &nv, &err), SIO_ERR_IO);
        assert_int_equal(sio_read_points_file(&rd, tu_tmp_path("test_io_pts0.vtk"), pts, 50, &nv, &err), SIO_OK);   /* still usable */
        assert_int_equal(nv, 30);
        sio_reader_free(&rd);
        assert_null(rd.buf);
        sio_reader_free(&rd);   /* twice is harmless */
        {   /* a reader with the user's allocator: its buffer is the only block it keeps */
            sio_allocator al = {ua_alloc, ua_free, &ua_live};
            memset(&rd, 0, sizeof rd); rd.alloc = al;
            assert_int_equal(sio_read_points_file(&rd, tu_tmp_path("test_io_pts3.vtk"), pts, 50, &nv, &err), SIO_OK);
            assert_int_equal(nv, 40);
            assert_true(ua_live == 1);
            sio_reader_free(&rd);
            assert_true(ua_live == 0);
        }
        for (f = 0; f < 5; f++) {
            char name[32];
            snprintf(name, sizeof name, "test_io_pts%lu.%s", (unsigned long)f, ff[f] == SIO_PLY ? "ply" : ff[f] == SIO_OFF ? "off" : "vtk");
            remove(tu_tmp_path(name));
        }
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_roundtrip_all),
        cmocka_unit_test(test_roundtrip_pairs),
        cmocka_unit_test(test_file_roundtrip_atomic),
        cmocka_unit_test(test_ply_handwritten),
        cmocka_unit_test(test_obj_off_handwritten),
        cmocka_unit_test(test_vtk_handwritten),
        cmocka_unit_test(test_stl_welding),
        cmocka_unit_test(test_malformed),
        cmocka_unit_test(test_malformed_binary),
        cmocka_unit_test(test_truncation),
        cmocka_unit_test(test_alloc_failure),
        cmocka_unit_test(test_real_meshes),
        cmocka_unit_test(test_misc),
        cmocka_unit_test(test_inflate_vectors),
        cmocka_unit_test(test_gzip_roundtrip),
        cmocka_unit_test(test_nifti_roundtrip),
        cmocka_unit_test(test_nifti_variants),
        cmocka_unit_test(test_nifti_malformed),
        cmocka_unit_test(test_metaimage),
        cmocka_unit_test(test_nrrd),
        cmocka_unit_test(test_volume_alloc_failure),
        cmocka_unit_test(test_real_volumes),
        cmocka_unit_test(test_femur_world_convention),
        cmocka_unit_test(test_result_codes),
        cmocka_unit_test(test_allocator_ex),
        cmocka_unit_test(test_points_reader),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
