/* ssm groom: label volumes -> groomed volumes (and genus-0 surfaces), the way ShapeWorks grooms.

   ssm groom [--largest] [--fill] [--close MM] [--open MM] [--antialias SIGMA_MM] [--sdf]
             [--isotropic MM] [--mirror x|y|z] [--crop MM] [--genus0] [--genus0-method M]
             [--json] --out DIR INPUT...

   Steps run in this fixed order, each only when asked for:
     1. mirror x|y|z    flip the samples along that index axis; origin, spacing and direction
                        unchanged, so the grid keeps its world box (smesh_mirror)
     2. largest         keep the largest 6-connected foreground component
     3. fill            fill cavities (background not 6-connected to the grid border)
     4. crop MM         foreground bounding box + MM on every side (zero-padded beyond the
                        input, so the margin is exact); origin moved accordingly
     5. close MM        binary closing with the Euclidean ball of radius MM
     6. open MM         binary opening with the ball of radius MM
     7. antialias S     float field, positive inside, zero level = boundary: Gaussian of sigma
                        S mm on the mask minus 0.5 (--sdf: Gaussian-smoothed signed distance)
     8. isotropic MM    resample to MM spacing: trilinear on the antialiased field, nearest on
                        labels (origin kept)
   Output DIR/<name>.nii.gz: uint8 labels, or float32 field after --antialias. The volume's
   foreground is any non-zero voxel. The reported surface is marching cubes of the output
   (labels: smesh_mc's default rule, foreground 6-connected; field: its zero level).
   --genus0 also writes DIR/<name>.vtk: smesh_genus0_surface of the groomed labels (after
   step 6, resampled like step 8), method refine (default), escalate or sphere.
   Each subject gives one record (text, or a JSON array with --json); a bad input is reported
   naming the file and the others are still processed; the exit status is then 1. */
#define _POSIX_C_SOURCE 200809L   /* strdup */
#include "cli.h"
#include "shape_io.h"
#include "simplex_mesh.h"
#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>

typedef struct groom_opts {
    int largest, fill, mirror, genus0, json, sdf;
    int label, all_labels;     /* --label L: that label is the foreground; --labels all: every non-zero */
    smesh_g0_method g0_method;
    double close_mm, open_mm, sigma_mm, iso_mm, crop_mm; /* 0 = step off */
    const char *out;
} groom_opts;

static const char *g0_name(smesh_g0_method m)
{
    return m == SMESH_G0_ESCALATE ? "escalate" : m == SMESH_G0_SPHERE ? "sphere" : "refine";
}

/* index space (spacing applied, origin 0) -> world: origin + D p; a left-handed D flips winding */
static smesh_grid grid_of(const void *data, smesh_dtype type, const size_t d[3], const double sp[3])
{
    smesh_grid g;
    memset(&g, 0, sizeof g);
    g.data = data; g.type = type;
    memcpy(g.dims, d, sizeof g.dims);
    memcpy(g.spacing, sp, sizeof g.spacing);
    return g;
}

/* the record being built for one subject */
typedef struct groom_rec {
    char steps[1024];
    size_t dims[3];
    double spacing[3];
    smesh_topology topo;
    int have_g0;
    smesh_g0_info g0;
    char g0_path[4096];
    char err[600];
} groom_rec;

/* "ssm groom: <message>" on stderr, kept for the JSON record */
static void gerr(groom_rec *r, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(r->err, sizeof r->err, fmt, ap);
    va_end(ap);
    fprintf(stderr, "ssm groom: %s\n", r->err);
}

static void add_step(groom_rec *r, const char *fmt, double a, double b)
{
    size_t n = strlen(r->steps);
    char tmp[160];
    snprintf(tmp, sizeof tmp, fmt, a, b);
    snprintf(r->steps + n, sizeof r->steps - n, "%s%s", n ? ", " : "", tmp);
}

/* What the steps of groom_one share: the volume, the mask (or the antialiased field) with its
   dims and spacing, the volume written, and what failed (the step's name and smesh code). */
typedef struct groom_work {
    sio_volume v, w;
    sio_error e;
    sio_result sr;
    smesh_result r;
    size_t d[3], N;
    double sp[3];
    uint8_t *m;
    float *field;
    char name[512];
    const char *what;
} groom_work;

/* Each step returns 0, 1 after an smesh_result failure (W->r, W->what: the caller prints it) or
   -1 after printing its own message. */
/* Step 1: the mask operations in order: mirror, largest component, fill, crop, close, open. */
static int groom_mask(groom_work *W, const groom_opts *o, groom_rec *rec)
{
    if (o->mirror) {
        W->what = "mirror";
        if ((W->r = smesh_mirror(W->m, 1, W->d, o->mirror - 1)) != SMESH_OK) return 1;
        add_step(rec, o->mirror == 1 ? "mirror x" : o->mirror == 2 ? "mirror y" : "mirror z", 0, 0);
    }
    if (o->largest) {
        smesh_cc_info ci;
        W->what = "largest component";
        if ((W->r = smesh_components(W->m, W->d, W->sp, NULL, &ci, NULL)) != SMESH_OK) return 1;
        add_step(rec, "largest (1 of %.0f components)", (double)ci.n_components, 0);
    }
    if (o->fill) {
        size_t filled;
        W->what = "fill";
        if ((W->r = smesh_fill_cavities(W->m, W->d, 6, &filled, NULL)) != SMESH_OK) return 1;
        add_step(rec, "fill (%.0f voxels)", (double)filled, 0);
    }
    if (o->crop_mm > 0) {
        smesh_grid g = grid_of(W->m, SMESH_U8, W->d, W->sp), c;
        ptrdiff_t lo[3];
        size_t cd[3];
        int a;
        W->what = "crop";
        if ((W->r = smesh_crop_box(lo, cd, &g, o->crop_mm)) != SMESH_OK) return 1;
        if ((W->r = smesh_crop(&c, &g, o->crop_mm, NULL)) != SMESH_OK) return 1;
        free(W->m);
        W->m = (uint8_t *)(uintptr_t)c.data; /* smesh's default allocator is malloc */
        for (a = 0; a < 3; a++) { /* origin + D (lo .* spacing) */
            double sh = (double)lo[0] * W->sp[0] * W->v.direction[3 * a] + (double)lo[1] * W->sp[1] * W->v.direction[3 * a + 1] +
                        (double)lo[2] * W->sp[2] * W->v.direction[3 * a + 2];
            W->v.origin[a] += sh;
        }
        memcpy(W->d, cd, sizeof W->d);
        W->N = W->d[0] * W->d[1] * W->d[2];
        add_step(rec, "crop %g mm", o->crop_mm, 0);
    }
    if (o->close_mm > 0) {
        W->what = "closing";
        if ((W->r = smesh_morph(W->m, W->d, W->sp, SMESH_CLOSE, o->close_mm, NULL)) != SMESH_OK) return 1;
        add_step(rec, "close %g mm", o->close_mm, 0);
    }
    if (o->open_mm > 0) {
        W->what = "opening";
        if ((W->r = smesh_morph(W->m, W->d, W->sp, SMESH_OPEN, o->open_mm, NULL)) != SMESH_OK) return 1;
        add_step(rec, "open %g mm", o->open_mm, 0);
    }
    return 0;
}

/* Step 2: antialiased field and isotropic resampling (labels nearest, field trilinear). */
static int groom_field(groom_work *W, const groom_opts *o, groom_rec *rec)
{
    if (o->sigma_mm > 0) {
        smesh_aa_params ap;
        memset(&ap, 0, sizeof ap);
        ap.method = o->sdf ? SMESH_AA_SDF : SMESH_AA_GAUSSIAN;
        ap.sigma_mm = o->sigma_mm;
        W->what = "antialias";
        if ((W->r = smesh_antialias(&W->field, W->m, W->d, W->sp, &ap, NULL)) != SMESH_OK) return 1;
        add_step(rec, o->sdf ? "antialias sdf sigma %g mm" : "antialias gaussian sigma %g mm", o->sigma_mm, 0);
    }
    if (o->iso_mm > 0) {
        smesh_grid g = grid_of(W->m, SMESH_U8, W->d, W->sp), out;
        W->what = "isotropic resampling";
        if ((W->r = smesh_resample(&out, &g, o->iso_mm, NULL)) != SMESH_OK) return 1;
        free(W->m);
        W->m = (uint8_t *)(uintptr_t)out.data;
        if (W->field) {
            smesh_grid gf = grid_of(W->field, SMESH_F32, W->d, W->sp), of;
            if ((W->r = smesh_resample(&of, &gf, o->iso_mm, NULL)) != SMESH_OK) return 1;
            free(W->field);
            W->field = (float *)(uintptr_t)of.data;
        }
        memcpy(W->d, out.dims, sizeof W->d);
        W->sp[0] = W->sp[1] = W->sp[2] = o->iso_mm;
        W->N = W->d[0] * W->d[1] * W->d[2];
        add_step(rec, W->field ? "isotropic %g mm (trilinear field)" : "isotropic %g mm (nearest labels)", o->iso_mm, 0);
    }
    return 0;
}

/* Step 3: the groomed volume written (uint8 labels or the float field). */
static int groom_write(groom_work *W, const char *path, const groom_opts *o, char *outpath, size_t outn, groom_rec *rec)
{
    size_t s;
    /* write the volume */
    W->w = W->v;
    W->w.data = (float *)malloc(sizeof(float) * (W->N ? W->N : 1));
    if (!W->w.data) { gerr(rec, "%s: out of memory", path); return -1; }
    W->w.nx = W->d[0]; W->w.ny = W->d[1]; W->w.nz = W->d[2];
    memcpy(W->w.spacing, W->sp, sizeof W->sp);
    for (s = 0; s < W->N; s++) W->w.data[s] = W->field ? W->field[s] : (float)W->m[s];
    cli_basename_noext(W->name, sizeof W->name, path);
    if (cli_join(outpath, outn, o->out, W->name, ".nii.gz")) { gerr(rec, "%s: output path too long", path); return -1; }
    W->sr = sio_write_nifti_file(outpath, &W->w, W->field ? 16 : 2, 1, &W->e);
    if (W->sr != SIO_OK) { gerr(rec, "%s: %s", outpath, W->e.msg[0] ? W->e.msg : sio_result_string(W->sr)); return -1; }
    memcpy(rec->dims, W->d, sizeof W->d);
    memcpy(rec->spacing, W->sp, sizeof W->sp);
    return 0;
}

/* Step 4: the output's surface and its topology for the record. */
static int groom_topology(groom_work *W, groom_rec *rec)
{
    {   /* the output's surface */
        smesh_grid g = grid_of(W->field ? (const void *)W->field : (const void *)W->m, W->field ? SMESH_F32 : SMESH_U8, W->d, W->sp);
        smesh_mc_params mp;
        smesh_trimesh tm;
        memset(&mp, 0, sizeof mp);
        if (W->field) mp.mode = SMESH_MC_ISO;
        W->what = "surface";
        if ((W->r = smesh_mc(&tm, &g, &mp, NULL)) != SMESH_OK) return 1;
        W->r = smesh_mesh_topology(&rec->topo, tm.tris, tm.n_tris, tm.n_points, NULL);
        smesh_trimesh_free(&tm);
        if (W->r != SMESH_OK) return 1;
    }
    return 0;
}

/* Step 5 (--genus0): a genus-0 surface of the mask, written in world coordinates. */
static int groom_genus0(groom_work *W, const char *path, const groom_opts *o, groom_rec *rec)
{
    size_t s;
    if (o->genus0) {
        smesh_grid g = grid_of(W->m, SMESH_U8, W->d, W->sp);
        smesh_g0_params gp;
        smesh_trimesh tm;
        sio_mesh sm;
        double *wp;
        memset(&gp, 0, sizeof gp);
        gp.method = o->g0_method;
        W->what = "genus-0 surface";
        if ((W->r = smesh_genus0_surface(&tm, &g, &gp, &rec->g0, NULL)) != SMESH_OK) return 1;
        memset(&sm, 0, sizeof sm);
        sm.nv = tm.n_points; sm.nt = tm.n_tris; sm.t = tm.tris;
        sm.v = (sio_real *)malloc(sizeof(sio_real) * 3 * (tm.n_points ? tm.n_points : 1));
        wp = (double *)malloc(sizeof(double) * 3 * (tm.n_points ? tm.n_points : 1));
        if (!sm.v || !wp) { free(sm.v); free(wp); smesh_trimesh_free(&tm); gerr(rec, "%s: out of memory", path); return -1; }
        for (s = 0; s < 3 * tm.n_points; s++) wp[s] = tm.points[s];
        cli_mesh_to_world(wp, tm.n_points, tm.tris, tm.n_tris, W->v.origin, W->v.direction);
        for (s = 0; s < 3 * tm.n_points; s++) sm.v[s] = (sio_real)wp[s];
        free(wp);
        if (cli_join(rec->g0_path, sizeof rec->g0_path, o->out, W->name, ".vtk")) {
            gerr(rec, "%s: output path too long", path);
            free(sm.v); smesh_trimesh_free(&tm); return -1;
        }
        W->sr = sio_write_mesh_file(rec->g0_path, &sm, SIO_AUTO, &W->e);
        free(sm.v);
        smesh_trimesh_free(&tm);
        if (W->sr != SIO_OK) { gerr(rec, "%s: %s", rec->g0_path, W->e.msg[0] ? W->e.msg : sio_result_string(W->sr)); return -1; }
        rec->have_g0 = 1;
    }
    return 0;
}

/* Returns 0 or -1 after printing "ssm groom: FILE: reason": read, then the steps above. */
static int groom_one(const char *path, const groom_opts *o, char *outpath, size_t outn, groom_rec *rec)
{
    groom_work W;
    size_t s;
    int rc = -1, k;
    memset(&W, 0, sizeof W);
    W.r = SMESH_OK;
    W.what = "";
    memset(rec, 0, sizeof *rec);
    W.sr = sio_read_volume_file(&W.v, path, &W.e);
    if (W.sr != SIO_OK) { gerr(rec, "%s: %s", path, W.e.msg[0] ? W.e.msg : sio_result_string(W.sr)); return -1; }
    W.d[0] = W.v.nx; W.d[1] = W.v.ny; W.d[2] = W.v.nz; W.N = W.d[0] * W.d[1] * W.d[2];
    memcpy(W.sp, W.v.spacing, sizeof W.sp);
    W.m = (uint8_t *)malloc(W.N ? W.N : 1);
    if (!W.m) { gerr(rec, "%s: out of memory", path); goto done; }
    {
        char le[256];
        if (cli_check_labels(W.v.data, W.N, o->label, o->all_labels, CLI_LABEL_HINT, le, sizeof le)) { gerr(rec, "%s: %s", path, le); goto done; }
    }
    for (s = 0; s < W.N; s++) {
        if (!isfinite(W.v.data[s])) { gerr(rec, "%s: voxel %lu is not finite", path, (unsigned long)s); goto done; }
        W.m[s] = o->label ? W.v.data[s] == (float)o->label : W.v.data[s] != 0.0f;
    }
    k = groom_mask(&W, o, rec);
    if (!k) k = groom_field(&W, o, rec);
    if (!k) k = groom_write(&W, path, o, outpath, outn, rec);
    if (!k) k = groom_topology(&W, rec);
    if (!k) k = groom_genus0(&W, path, o, rec);
    if (k == 1) gerr(rec, "%s: %s: %s", path, W.what, smesh_result_string(W.r));
    if (!k) rc = 0;
done:
    free(W.m); free(W.field); free(W.w.data);
    sio_volume_free(&W.v);
    return rc;
}

static void print_record(const groom_opts *o, const char *in, const char *out, const groom_rec *r, int first)
{
    if (!o->json) {
        printf("%s -> %s: %s; dims %lux%lux%lu spacing %g %g %g; surface euler %ld genus %ld components %lu",
               in, out, r->steps[0] ? r->steps : "no steps", (unsigned long)r->dims[0], (unsigned long)r->dims[1],
               (unsigned long)r->dims[2], r->spacing[0], r->spacing[1], r->spacing[2], r->topo.euler, r->topo.genus,
               (unsigned long)r->topo.n_components);
        if (r->have_g0)
            printf("; genus0 (%s) %s euler %ld components %lu", g0_name(o->g0_method), r->g0_path, r->g0.topology.euler,
                   (unsigned long)r->g0.topology.n_components);
        printf("\n");
        return;
    }
    printf("%s{\"input\": ", first ? "" : ",\n");
    cli_json_string(stdout, in);
    printf(", \"output\": "); cli_json_string(stdout, out);
    printf(", \"steps\": "); cli_json_string(stdout, r->steps);
    printf(", \"dims\": [%lu, %lu, %lu], \"spacing\": [%.17g, %.17g, %.17g]", (unsigned long)r->dims[0],
           (unsigned long)r->dims[1], (unsigned long)r->dims[2], r->spacing[0], r->spacing[1], r->spacing[2]);
    printf(", \"surface\": {\"euler\": %ld, \"genus\": %ld, \"components\": %lu, \"boundary_edges\": %lu}",
           r->topo.euler, r->topo.genus, (unsigned long)r->topo.n_components, (unsigned long)r->topo.n_boundary_edges);
    if (r->have_g0) {
        printf(", \"genus0\": {\"output\": "); cli_json_string(stdout, r->g0_path);
        printf(", \"method\": \"%s\", \"euler\": %ld, \"genus\": %ld, \"components\": %lu, \"closing_mm\": %.17g, "
               "\"sigma_mm\": %.17g, \"iterations\": %d, \"vertices\": %lu}",
               g0_name(o->g0_method), r->g0.topology.euler, r->g0.topology.genus, (unsigned long)r->g0.topology.n_components,
               r->g0.close_mm, r->g0.sigma_mm, r->g0.iterations, (unsigned long)r->g0.topology.n_vertices);
    }
    printf("}");
}

/* the options of ssm groom that take a value */
static int groom_takes_value(const char *s)
{
    static const char *const v[] = {"--out", "--label", "--labels", "--close", "--open", "--antialias", "--isotropic", "--crop",
                                    "--mirror", "--genus0-method", NULL};
    size_t i;
    for (i = 0; v[i]; i++) if (!strcmp(s, v[i])) return 1;
    return 0;
}

static int parse_mm(const char *opt, const char *s, double *out, int allow_zero)
{
    if (cli_parse_double(opt, s, out)) return -1;
    if (*out < 0 || (!allow_zero && *out == 0)) { fprintf(stderr, "ssm groom: %s expects a positive number of mm, got '%s'\n", opt, s); return -1; }
    return 0;
}

/* one subject's line of DIR/qc.json */
static void qc_subject(FILE *f, const char *in, const char *nii, const char *vtk, const char *err, int first)
{
    fprintf(f, "%s    {\"input\": ", first ? "" : ",\n");
    cli_json_string(f, in);
    if (nii) { fprintf(f, ", \"output\": "); cli_json_string(f, nii); }
    if (vtk) { fprintf(f, ", \"surface\": "); cli_json_string(f, vtk); }
    if (err) { fprintf(f, ", \"error\": "); cli_json_string(f, err); }
    fprintf(f, "}");
}

/* A subject that failed keeps nothing of this run (a volume written before its surface failed
   would look current); an earlier run's copy stays <file>.stale (cli_outputs_begin_ext). */
static void remove_partial(const char *dir, const char *name, const char *ext)
{
    char p[4200];
    if (!cli_join(p, sizeof p, dir, name, ext)) remove(p);
}

int cmd_groom(int argc, char **argv)
{
    static const char *const exts[] = {"nii.gz", "vtk", NULL};
    groom_opts o;
    int a, first_in = -1, nbad = 0, first = 1, nin = 0, k = 0, rc;
    char **names = NULL, qcpath[4200], qctmp[4300];
    FILE *qc = NULL;
    cli_run_files rf;
    memset(&o, 0, sizeof o);
    memset(&rf, 0, sizeof rf);
    for (a = 0; a < argc; a++) {
        const char *s = argv[a];
        if (!strcmp(s, "--quiet")) continue;
        else if (!strcmp(s, "--help")) goto usage;
        else if (!strcmp(s, "--largest")) o.largest = 1;
        else if (!strcmp(s, "--fill")) o.fill = 1;
        else if (!strcmp(s, "--genus0")) o.genus0 = 1;
        else if (!strcmp(s, "--json")) o.json = 1;
        else if (!strcmp(s, "--sdf")) o.sdf = 1;
        else if (!strcmp(s, "--out") && a + 1 < argc) o.out = argv[++a];
        else if (!strcmp(s, "--label") && a + 1 < argc) { size_t L; if (cli_parse_size("--label", argv[++a], &L, 1, 1u << 30)) goto usage; o.label = (int)L; }
        else if (!strcmp(s, "--labels") && a + 1 < argc) {
            if (strcmp(argv[++a], "all")) { fprintf(stderr, "ssm groom: --labels takes 'all' (every non-zero label as one foreground), got '%s'\n", argv[a]); goto usage; }
            o.all_labels = 1;
        }
        else if (!strcmp(s, "--close") && a + 1 < argc) { if (parse_mm(s, argv[++a], &o.close_mm, 1)) goto usage; }
        else if (!strcmp(s, "--open") && a + 1 < argc) { if (parse_mm(s, argv[++a], &o.open_mm, 1)) goto usage; }
        else if (!strcmp(s, "--antialias") && a + 1 < argc) { if (parse_mm(s, argv[++a], &o.sigma_mm, 0)) goto usage; }
        else if (!strcmp(s, "--isotropic") && a + 1 < argc) { if (parse_mm(s, argv[++a], &o.iso_mm, 0)) goto usage; }
        else if (!strcmp(s, "--crop") && a + 1 < argc) { if (parse_mm(s, argv[++a], &o.crop_mm, 0)) goto usage; }
        else if (!strcmp(s, "--mirror") && a + 1 < argc) {
            const char *x = argv[++a];
            if (!strcmp(x, "x")) o.mirror = 1; else if (!strcmp(x, "y")) o.mirror = 2; else if (!strcmp(x, "z")) o.mirror = 3;
            else { fprintf(stderr, "ssm groom: --mirror expects x, y or z, got '%s'\n", x); goto usage; }
        }
        else if (!strcmp(s, "--genus0-method") && a + 1 < argc) {
            const char *x = argv[++a];
            if (!strcmp(x, "refine")) o.g0_method = SMESH_G0_REFINE;
            else if (!strcmp(x, "escalate")) o.g0_method = SMESH_G0_ESCALATE;
            else if (!strcmp(x, "sphere")) o.g0_method = SMESH_G0_SPHERE;
            else { fprintf(stderr, "ssm groom: --genus0-method expects refine, escalate or sphere, got '%s'\n", x); goto usage; }
            o.genus0 = 1;
        }
        else if (s[0] == '-' && s[1]) { fprintf(stderr, "ssm groom: unknown or incomplete option %s\n", s); goto usage; }
        else { if (first_in < 0) first_in = a; nin++; }
    }
    if (!o.out || nin == 0) { fprintf(stderr, "ssm groom: --out DIR and at least one INPUT are required\n"); goto usage; }
    if (o.label && o.all_labels) { fprintf(stderr, "ssm groom: --label and --labels all contradict each other; give one\n"); goto usage; }
    names = (char **)calloc(2 * (size_t)nin + 1, sizeof *names);
    if (!names) { fprintf(stderr, "ssm groom: out of memory\n"); return CLI_EFAIL; }
    for (a = 0; a < argc; a++) {   /* two inputs of one name would write one output */
        int b;
        char na[512], nb[512];
        if (argv[a][0] == '-' && argv[a][1]) { if (groom_takes_value(argv[a])) a++; continue; }
        cli_basename_noext(na, sizeof na, argv[a]);
        for (b = a + 1; b < argc; b++) {
            if (argv[b][0] == '-' && argv[b][1]) { if (groom_takes_value(argv[b])) b++; continue; }
            cli_basename_noext(nb, sizeof nb, argv[b]);
            if (!strcmp(na, nb)) {
                fprintf(stderr, "ssm groom: %s and %s would both write %s/%s.nii.gz; give inputs distinct names\n", argv[a], argv[b], o.out, na);
                free(names);
                goto usage;
            }
        }
    }
    if (cli_mkdirs(o.out)) { fprintf(stderr, "ssm groom: %s: cannot create the directory\n", o.out); free(names); return CLI_EFAIL; }
    cli_outputs_begin_ext("groom", argc, argv, exts, &rf);   /* earlier outputs in DIR marked .stale (cli.h) */
    if (!(qc = cli_qc_open("groom", o.out, qcpath, sizeof qcpath, qctmp, sizeof qctmp))) { cli_outputs_restore(&rf); free(names); return CLI_EFAIL; }
    fprintf(qc, "{\n  \"command\": \"groom\",\n  \"subjects\": [\n");
    if (o.json) printf("[\n");
    for (a = 0; a < argc; a++) {
        const char *s = argv[a];
        char outpath[4096];
        groom_rec rec;
        char name[512];
        /* skip options and their values */
        if (s[0] == '-' && s[1]) {
            if (groom_takes_value(s)) a++;
            continue;
        }
        cli_progress("ssm groom: %s\n", s);
        cli_basename_noext(name, sizeof name, s);
        if (groom_one(s, &o, outpath, sizeof outpath, &rec)) {
            nbad++;
            remove_partial(o.out, name, ".nii.gz");
            if (o.genus0) remove_partial(o.out, name, ".vtk");
            qc_subject(qc, s, NULL, NULL, rec.err, k == 0);
            k++;
            if (o.json) {
                printf("%s{\"input\": ", first ? "" : ",\n");
                cli_json_string(stdout, s);
                printf(", \"error\": "); cli_json_string(stdout, rec.err); printf("}");
                first = 0;
            }
            continue;
        }
        print_record(&o, s, outpath, &rec, first);
        first = 0;
        {
            char nii[600], vtk[600];
            snprintf(nii, sizeof nii, "%s.nii.gz", name);
            snprintf(vtk, sizeof vtk, "%s.vtk", name);
            qc_subject(qc, s, nii, rec.have_g0 ? vtk : NULL, NULL, k == 0);
            k++;
            names[2 * (size_t)(k - 1)] = strdup(nii);
            if (rec.have_g0) names[2 * (size_t)(k - 1) + 1] = strdup(vtk);
            if (!names[2 * (size_t)(k - 1)] || (rec.have_g0 && !names[2 * (size_t)(k - 1) + 1])) {
                fprintf(stderr, "ssm groom: out of memory\n");
                nbad++;
            }
        }
    }
    if (o.json) printf("\n]\n");
    /* the manifest: this run's files, which ssm eval DIR (its meshes) takes */
    fprintf(qc, "\n  ],\n  ");
    cli_write_manifest_list(qc, o.out, names, 2 * (size_t)nin);
    fprintf(qc, "\n}\n");
    cli_names_free(names, 2 * (size_t)nin);
    rc = nbad ? CLI_EFAIL : CLI_OK;
    if (cli_qc_close("groom", qc, qctmp, qcpath, 0, -1, (size_t)nin)) rc = CLI_EFAIL;
    if (cli_outputs_end("groom", &rf)) rc = CLI_EFAIL;
    if (nbad) fprintf(stderr, "ssm groom: %d of %d inputs failed (see %s)\n", nbad, nin, qcpath);
    return rc;
usage:
    fprintf(stderr, "usage: ssm groom [--label L | --labels all] [--largest] [--fill] [--close MM] [--open MM] [--antialias SIGMA_MM] [--sdf]\n"
                    "                 [--isotropic MM] [--mirror x|y|z] [--crop MM] [--genus0] [--genus0-method refine|escalate|sphere]\n"
                    "                 [--json] --out DIR INPUT...\n");
    return CLI_EUSAGE;
}
