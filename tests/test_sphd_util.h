/* Test helper shared by the sph_demons.h tests (test_sph_demons.c, test_spharm.c): an
   icosphere as plain malloc'd copies (freed by tfree). Include after sph_demons.h. */
#ifndef SHAPEKIT_TEST_SPHD_UTIL_H
#define SHAPEKIT_TEST_SPHD_UTIL_H
typedef struct tmesh { sphd_real *v; uint32_t *t; size_t nv, nt; } tmesh;
static tmesh ico(unsigned level)
{
    sphd_mesh m;
    tmesh o;
    assert_int_equal(sphd_icosphere(&m, level, NULL), SPHD_OK);
    o.nv = m.nv; o.nt = m.nt;
    o.v = (sphd_real *)malloc(3 * m.nv * sizeof(sphd_real));
    o.t = (uint32_t *)malloc(3 * m.nt * sizeof(uint32_t));
    memcpy(o.v, m.verts, 3 * m.nv * sizeof(sphd_real));
    memcpy(o.t, m.tris, 3 * m.nt * sizeof(uint32_t));
    sphd_mesh_free(&m);
    return o;
}
static void tfree(tmesh *m) { free(m->v); free(m->t); memset(m, 0, sizeof *m); }
#endif
