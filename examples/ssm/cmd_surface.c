/* ssm surface | simplex: label volume -> smoothed surface -> dual 2-simplex mesh. */
#include "cli.h"
#include "shape_io.h"
#include "simplex_mesh.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* index -> world: origin + D (spacing .* index). MC runs with origin 0 and the spacing, then
   the direction cosines and origin are applied here; a left-handed D flips the winding back. */
/* MC runs with origin 0 and the spacing; direction cosines and origin are applied after,
   and a left-handed D flips the winding back to outward. */

int cli_surface_from_volume(const char *cmd, const char *path, const cli_surface_opts *o,
                            double **pts, size_t *np, uint32_t **tris, size_t *nt)
{
    sio_volume v;
    sio_error e;
    sio_result sr;
    smesh_grid g;
    smesh_mc_params mp;
    smesh_trimesh tm;
    smesh_result r;
    size_t i, fg = 0, nvox;
    memset(&v, 0, sizeof v);
    memset(&e, 0, sizeof e);
    *pts = NULL; *tris = NULL; *np = *nt = 0;
    sr = sio_read_volume_file(&v, path, &e);
    if (sr != SIO_OK) { fprintf(stderr, "ssm %s: %s: %s\n", cmd, path, e.msg[0] ? e.msg : sio_result_string(sr)); return -1; }
    nvox = v.nx * v.ny * v.nz;
    {
        char le[256];
        if (cli_check_labels(v.data, nvox, o->label, o->all_labels, o->label_hint ? CLI_LABEL_HINT : NULL, le, sizeof le)) {
            fprintf(stderr, "ssm %s: %s: %s\n", cmd, path, le); sio_volume_free(&v); return -1;
        }
    }
    for (i = 0; i < nvox; i++) {
        if (!isfinite(v.data[i])) { fprintf(stderr, "ssm %s: %s: voxel %lu is not finite\n", cmd, path, (unsigned long)i); sio_volume_free(&v); return -1; }
        fg += o->label ? v.data[i] == (float)o->label : v.data[i] != 0.0f;
    }
    if (fg == 0) {
        fprintf(stderr, "ssm %s: %s: empty volume (no voxel %s)\n", cmd, path, o->label ? "with that label" : "is non-zero");
        sio_volume_free(&v); return -1;
    }
    if (o->groom || o->genus0) {
        /* Grooming on a 0/1 copy: largest 6-connected component, enclosed cavities filled. */
        size_t d[3];
        smesh_cc_params cp;
        uint8_t *m8 = (uint8_t *)malloc(nvox);
        if (!m8) { fprintf(stderr, "ssm %s: out of memory\n", cmd); sio_volume_free(&v); return -1; }
        for (i = 0; i < nvox; i++) m8[i] = o->label ? v.data[i] == (float)o->label : v.data[i] != 0.0f;
        d[0] = v.nx; d[1] = v.ny; d[2] = v.nz;
        memset(&cp, 0, sizeof cp);
        r = smesh_components(m8, d, v.spacing, &cp, NULL, NULL);
        if (r == SMESH_OK) r = smesh_fill_cavities(m8, d, 6, NULL, NULL);
        if (r == SMESH_OK && o->genus0) {
            smesh_g0_params gp;
            smesh_g0_info gi;
            memset(&g, 0, sizeof g);
            g.data = m8; g.type = SMESH_U8;
            memcpy(g.dims, d, sizeof g.dims);
            for (i = 0; i < 3; i++) g.spacing[i] = v.spacing[i];
            memset(&gp, 0, sizeof gp);
            memset(&gi, 0, sizeof gi);
            memset(&tm, 0, sizeof tm);
            r = smesh_genus0_surface(&tm, &g, &gp, &gi, NULL);
            if (r == SMESH_OK && gi.topology.genus != 0) { smesh_trimesh_free(&tm); r = SMESH_ERR_TOPOLOGY; }
            free(m8);
            if (r != SMESH_OK) { fprintf(stderr, "ssm %s: %s: genus-0 surface: %s\n", cmd, path, smesh_result_string(r)); sio_volume_free(&v); return -1; }
            goto have_mesh;
        }
        if (r != SMESH_OK) { free(m8); fprintf(stderr, "ssm %s: %s: grooming: %s\n", cmd, path, smesh_result_string(r)); sio_volume_free(&v); return -1; }
        for (i = 0; i < nvox; i++) v.data[i] = m8[i];
        free(m8);
    }
    memset(&g, 0, sizeof g);
    g.data = v.data; g.type = SMESH_F32;
    g.dims[0] = v.nx; g.dims[1] = v.ny; g.dims[2] = v.nz;
    for (i = 0; i < 3; i++) { g.spacing[i] = v.spacing[i]; g.origin[i] = 0.0; }
    memset(&mp, 0, sizeof mp);
    mp.mode = (o->label && !o->groom) ? SMESH_MC_LABEL : SMESH_MC_NONZERO;
    mp.level = o->label;
    memset(&tm, 0, sizeof tm);
    r = smesh_mc(&tm, &g, &mp, NULL);
    if (r != SMESH_OK) { fprintf(stderr, "ssm %s: %s: %s\n", cmd, path, smesh_result_string(r)); sio_volume_free(&v); return -1; }
    if (o->smooth > 0) {
        smesh_taubin_params tp;
        memset(&tp, 0, sizeof tp);
        tp.iterations = o->smooth;
        r = smesh_taubin(tm.points, tm.n_points, tm.tris, tm.n_tris, &tp, NULL);
        if (r != SMESH_OK) { fprintf(stderr, "ssm %s: %s: smoothing: %s\n", cmd, path, smesh_result_string(r)); smesh_trimesh_free(&tm); sio_volume_free(&v); return -1; }
    }
have_mesh:
    *pts = (double *)malloc(sizeof(double) * 3 * tm.n_points);
    *tris = (uint32_t *)malloc(sizeof(uint32_t) * 3 * tm.n_tris);
    if (!*pts || !*tris) {
        fprintf(stderr, "ssm %s: out of memory\n", cmd);
        free(*pts); free(*tris); *pts = NULL; *tris = NULL;
        smesh_trimesh_free(&tm); sio_volume_free(&v); return -1;
    }
    for (i = 0; i < 3 * tm.n_points; i++) (*pts)[i] = (double)tm.points[i];
    memcpy(*tris, tm.tris, sizeof(uint32_t) * 3 * tm.n_tris);
    *np = tm.n_points; *nt = tm.n_tris;
    cli_mesh_to_world(*pts, *np, *tris, *nt, v.origin, v.direction);
    smesh_trimesh_free(&tm);
    sio_volume_free(&v);
    return 0;
}

static int write_mesh(const char *cmd, const char *out, double *p, size_t np, uint32_t *t, size_t nt)
{
    sio_mesh m;
    sio_error e;
    memset(&m, 0, sizeof m);
    memset(&e, 0, sizeof e);
    m.nv = np; m.nt = nt; m.v = p; m.t = t;
    if (sio_write_mesh_file(out, &m, SIO_AUTO, &e) != SIO_OK) {
        fprintf(stderr, "ssm %s: %s: %s\n", cmd, out, e.msg);
        return -1;
    }
    return 0;
}

static int surface_or_simplex(int argc, char **argv, int simplex)
{
    const char *cmd = simplex ? "simplex" : "surface", *out = NULL, *in = NULL;
    cli_surface_opts o;
    double *p = NULL;
    uint32_t *t = NULL;
    size_t np = 0, nt = 0, v;
    int a, rc = CLI_EFAIL, fan = 1;
    memset(&o, 0, sizeof o);
    o.smooth = 10; o.label_hint = 1;   /* this command takes --label / --labels all */
    for (a = 0; a < argc; a++) {
        if (!strcmp(argv[a], "--quiet")) continue;
        else if (!strcmp(argv[a], "--help")) goto usage;
        else if (!strcmp(argv[a], "--out") && a + 1 < argc) out = argv[++a];
        else if (!strcmp(argv[a], "--smooth") && a + 1 < argc) { if (cli_parse_size("--smooth", argv[++a], &v, 0, 100000)) goto usage; o.smooth = (int)v; }
        else if (!strcmp(argv[a], "--label") && a + 1 < argc) { if (cli_parse_size("--label", argv[++a], &v, 1, 1u << 30)) goto usage; o.label = (int)v; }
        else if (!strcmp(argv[a], "--labels") && a + 1 < argc) {
            if (strcmp(argv[++a], "all")) { fprintf(stderr, "ssm %s: --labels takes 'all' (every non-zero label as one foreground), got '%s'\n", cmd, argv[a]); goto usage; }
            o.all_labels = 1;
        }
        else if (simplex && !strcmp(argv[a], "--tri") && a + 1 < argc) {
            a++;
            if (!strcmp(argv[a], "fan")) fan = 1; else if (!strcmp(argv[a], "dual")) fan = 0;
            else { fprintf(stderr, "ssm simplex: --tri expects fan|dual\n"); goto usage; }
        }
        else if (argv[a][0] == '-' && argv[a][1]) { fprintf(stderr, "ssm %s: unknown or incomplete option %s\n", cmd, argv[a]); goto usage; }
        else if (!in) in = argv[a];
        else { fprintf(stderr, "ssm %s: one VOLUME expected, got also %s\n", cmd, argv[a]); goto usage; }
    }
    if (!out || !in) { fprintf(stderr, "ssm %s: --out MESH and a VOLUME are required\n", cmd); goto usage; }
    if (o.label && o.all_labels) { fprintf(stderr, "ssm %s: --label and --labels all contradict each other; give one\n", cmd); goto usage; }
    if (sio_format_from_path(out) == SIO_AUTO) { fprintf(stderr, "ssm %s: %s: unknown mesh extension (.vtk .ply .stl .obj .off)\n", cmd, out); goto usage; }
    if (cli_surface_from_volume(cmd, in, &o, &p, &np, &t, &nt)) goto done;
    if (simplex) {
        smesh_simplex s;
        smesh_trimesh tm;
        smesh_result r;
        size_t i;
        smesh_real *sp = (smesh_real *)malloc(sizeof(smesh_real) * 3 * np);
        if (!sp) { fprintf(stderr, "ssm simplex: out of memory\n"); goto done; }
        for (i = 0; i < 3 * np; i++) sp[i] = (smesh_real)p[i];
        memset(&s, 0, sizeof s);
        r = smesh_dual(&s, sp, np, t, nt, NULL);
        free(sp);
        if (r != SMESH_OK) {
            fprintf(stderr, "ssm simplex: %s: %s (the surface must be a closed manifold)\n", in, smesh_result_string(r));
            goto done;
        }
        memset(&tm, 0, sizeof tm);
        r = smesh_simplex_to_trimesh(&tm, &s, fan ? SMESH_TRI_FAN : SMESH_TRI_DUAL, NULL);
        smesh_simplex_free(&s);
        if (r != SMESH_OK) { fprintf(stderr, "ssm simplex: %s: %s\n", in, smesh_result_string(r)); goto done; }
        free(p); free(t);
        p = (double *)malloc(sizeof(double) * 3 * tm.n_points);
        t = (uint32_t *)malloc(sizeof(uint32_t) * 3 * tm.n_tris);
        if (!p || !t) { smesh_trimesh_free(&tm); fprintf(stderr, "ssm simplex: out of memory\n"); goto done; }
        for (i = 0; i < 3 * tm.n_points; i++) p[i] = (double)tm.points[i];
        memcpy(t, tm.tris, sizeof(uint32_t) * 3 * tm.n_tris);
        np = tm.n_points; nt = tm.n_tris;
        smesh_trimesh_free(&tm);
    }
    if (write_mesh(cmd, out, p, np, t, nt)) goto done;
    printf("{\"input\": "); cli_json_string(stdout, in);
    printf(", \"output\": "); cli_json_string(stdout, out);
    printf(", \"points\": %lu, \"triangles\": %lu, \"euler\": %ld}\n", (unsigned long)np, (unsigned long)nt,
           (long)np - (long)(3 * nt / 2) + (long)nt);
    rc = CLI_OK;
    goto done;
usage:
    fprintf(stderr, simplex ? "usage: ssm simplex [--smooth N] [--label L | --labels all] [--tri fan|dual] --out MESH VOLUME\n"
                            : "usage: ssm surface [--smooth N] [--label L | --labels all] --out MESH VOLUME\n");
    fprintf(stderr, "       a volume with several labels needs --label L (one structure) or --labels all (merged)\n");
    rc = CLI_EUSAGE;
done:
    free(p); free(t);
    return rc;
}

int cmd_surface(int argc, char **argv) { return surface_or_simplex(argc, argv, 0); }
int cmd_simplex(int argc, char **argv) { return surface_or_simplex(argc, argv, 1); }
