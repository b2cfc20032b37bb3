/* ssm synth: write a ground-truth synthetic population (examples/synth.h) to disk:
   DIR/<kind>_<i>.nii.gz label volumes, DIR/truth/<kind>_<i>.vtk true surfaces (one
   connectivity for all subjects) and DIR/truth.json (coefficients and pose per subject). */
#include "cli.h"
#include "shape_io.h"
#include "synth.h"
#include <stdlib.h>
#include <string.h>

static int parse_kind(const char *s)
{
    int k;
    for (k = 0; k < SYNTH_KIND_COUNT; k++) if (!strcmp(s, synth_kind_name(k))) return k;
    return -1;
}

static int cli_synth_write_(const char *cmd, const synth_population_params *p, const char *out, const char *tdir, char **files, char ***files_out);

int cli_synth_write(const char *cmd, const synth_population_params *p, const char *out, char ***files_out)
{
    char tdir[4096];
    char **files = NULL;
    int rc;
    cli_run_files rv[SYNTH_KIND_COUNT], rt[SYNTH_KIND_COUNT];
    int kd;
    if (cli_join(tdir, sizeof tdir, out, "truth", "") || cli_mkdirs(tdir)) { fprintf(stderr, "ssm %s: %s: cannot create directory\n", cmd, out); return -1; }
    if (files_out) { files = (char **)calloc(p->count, sizeof(char *)); if (!files) return -1; }
    /* an earlier population in DIR (any kind, any count) becomes <file>.stale, so a rerun with fewer
       subjects leaves no DIR/bean_07.nii.gz or truth/bean_07.vtk looking current; the files written
       again lose their .stale copy (cli_outputs_end) */
    for (kd = 0; kd < SYNTH_KIND_COUNT; kd++) {
        char pre[64];
        snprintf(pre, sizeof pre, "%s_", synth_kind_name(kd));
        cli_outputs_begin_prefix(cmd, out, pre, kd == 0 ? "truth.json" : NULL, &rv[kd]);
        cli_outputs_begin_prefix(cmd, tdir, pre, NULL, &rt[kd]);
    }
    rc = cli_synth_write_(cmd, p, out, tdir, files, files_out);
    for (kd = 0; kd < SYNTH_KIND_COUNT; kd++) {   /* rf.dir must outlive the call: out and tdir do */
        cli_outputs_end(cmd, &rv[kd]);
        cli_outputs_end(cmd, &rt[kd]);
    }
    return rc;
}

static int cli_synth_write_(const char *cmd, const synth_population_params *p, const char *out, const char *tdir, char **files, char ***files_out)
{
    char path[4300], name[128], jpath[4300], jtmp[4400];
    size_t i, k;
    FILE *js;
    cli_join(jpath, sizeof jpath, out, "truth", ".json");
    snprintf(jtmp, sizeof jtmp, "%s.tmp", jpath);
    js = fopen(jtmp, "w");
    if (!js) { fprintf(stderr, "ssm %s: %s: cannot write\n", cmd, jtmp); free(files); return -1; }
    fprintf(js, "{\n  \"kind\": \"%s\",\n  \"count\": %lu,\n  \"seed\": %llu,\n  \"subjects\": [\n", synth_kind_name(p->kind),
            (unsigned long)p->count, (unsigned long long)p->seed);
    for (i = 0; i < p->count; i++) {
        synth_subject s;
        sio_volume v;
        sio_mesh m;
        sio_error e;
        size_t n;
        synth_result sr = synth_subject_generate(p, i, 1, &s);
        if (sr != SYNTH_OK) { fprintf(stderr, "ssm %s: subject %lu: %s\n", cmd, (unsigned long)i, synth_result_string(sr)); goto fail; }
        snprintf(name, sizeof name, "%s_%02lu", synth_kind_name(p->kind), (unsigned long)i);
        memset(&v, 0, sizeof v);
        v.nx = s.dims[0]; v.ny = s.dims[1]; v.nz = s.dims[2];
        n = v.nx * v.ny * v.nz;
        v.data = (float *)malloc(n * sizeof(float));
        if (!v.data) { synth_subject_free(&s); fprintf(stderr, "ssm %s: out of memory\n", cmd); goto fail; }
        for (k = 0; k < n; k++) v.data[k] = s.labels[k];
        for (k = 0; k < 3; k++) { v.spacing[k] = s.spacing[k]; v.origin[k] = s.origin[k]; }
        v.direction[0] = v.direction[4] = v.direction[8] = 1;
        cli_join(path, sizeof path, out, name, ".nii.gz");
        memset(&e, 0, sizeof e);
        if (sio_write_nifti_file(path, &v, 2, 1, &e) != SIO_OK) {
            fprintf(stderr, "ssm %s: %s: %s\n", cmd, path, e.msg); free(v.data); synth_subject_free(&s); goto fail;
        }
        free(v.data);
        if (files) { files[i] = (char *)malloc(strlen(path) + 1); if (files[i]) strcpy(files[i], path); }
        memset(&m, 0, sizeof m);
        m.nv = s.nv; m.nt = s.nt; m.v = s.verts; m.t = s.tris;
        cli_join(path, sizeof path, tdir, name, ".vtk");
        if (sio_write_mesh_file(path, &m, SIO_VTK, &e) != SIO_OK) {
            fprintf(stderr, "ssm %s: %s: %s\n", cmd, path, e.msg); synth_subject_free(&s); goto fail;
        }
        fprintf(js, "    {\"name\": \"%s\", \"coefficients\": [", name);
        for (k = 0; k < s.truth.n_modes; k++) fprintf(js, "%s%.10g", k ? ", " : "", (double)s.truth.coeff[k]);
        fprintf(js, "], \"mode_sd_mm\": [");
        for (k = 0; k < s.truth.n_modes; k++) fprintf(js, "%s%.10g", k ? ", " : "", (double)s.truth.mode_sd[k]);
        fprintf(js, "], \"scale\": %.10g, \"rotation\": [", (double)s.truth.scale);
        for (k = 0; k < 9; k++) fprintf(js, "%s%.10g", k ? ", " : "", (double)s.truth.rotation[k]);
        fprintf(js, "], \"translation\": [%.10g, %.10g, %.10g]}%s\n", (double)s.truth.translation[0],
                (double)s.truth.translation[1], (double)s.truth.translation[2], i + 1 < p->count ? "," : "");
        synth_subject_free(&s);
    }
    fprintf(js, "  ]\n}\n");
    if (fclose(js) != 0 || rename(jtmp, jpath) != 0) { fprintf(stderr, "ssm %s: %s: cannot write\n", cmd, jpath); js = NULL; goto fail; }
    if (files_out) *files_out = files;
    return 0;
fail:
    if (js) { fclose(js); remove(jtmp); }
    if (files) { for (i = 0; i < p->count; i++) free(files[i]); free(files); }
    return -1;
}

int cmd_synth(int argc, char **argv)
{
    synth_population_params p;
    const char *out = NULL;
    int a, k;
    size_t v;
    double d;
    memset(&p, 0, sizeof p);
    p.kind = SYNTH_BEAN;
    for (a = 0; a < argc; a++) {
        if (!strcmp(argv[a], "--quiet")) continue;
        else if (!strcmp(argv[a], "--help")) goto usage;
        else if (!strcmp(argv[a], "--out") && a + 1 < argc) out = argv[++a];
        else if (!strcmp(argv[a], "--kind") && a + 1 < argc) {
            if ((k = parse_kind(argv[++a])) < 0) { fprintf(stderr, "ssm synth: unknown --kind %s\n", argv[a]); goto usage; }
            p.kind = k;
        }
        else if (!strcmp(argv[a], "--count") && a + 1 < argc) { if (cli_parse_size("--count", argv[++a], &v, 1, 100000)) goto usage; p.count = v; }
        else if (!strcmp(argv[a], "--seed") && a + 1 < argc) { uint64_t s; if (cli_parse_u64("--seed", argv[++a], &s)) goto usage; p.seed = s; }
        else if (!strcmp(argv[a], "--vertices") && a + 1 < argc) { if (cli_parse_size("--vertices", argv[++a], &v, 12, 10000000)) goto usage; p.target_vertices = v; }
        else if (!strcmp(argv[a], "--spacing") && a + 1 < argc) { if (cli_parse_double("--spacing", argv[++a], &d)) goto usage; if (d <= 0) { fprintf(stderr, "ssm synth: --spacing (voxel size, mm) must be positive, got %s\n", argv[a]); goto usage; } p.spacing[0] = p.spacing[1] = p.spacing[2] = d; }
        else if (!strcmp(argv[a], "--mode-scale") && a + 1 < argc) { if (cli_parse_double("--mode-scale", argv[++a], &d)) goto usage; if (d <= 0) { fprintf(stderr, "ssm synth: --mode-scale (factor on the modes' sd) must be positive, got %s\n", argv[a]); goto usage; } p.mode_scale = d; }
        else { fprintf(stderr, "ssm synth: unknown or incomplete option %s\n", argv[a]); goto usage; }
    }
    if (!out) { fprintf(stderr, "ssm synth: --out DIR is required\n"); goto usage; }
    if (!p.count) p.count = 20;
    if (cli_synth_write("synth", &p, out, NULL)) return CLI_EFAIL;
    cli_progress("ssm synth: %lu %s subjects -> %s (volumes), %s/truth (true surfaces, truth.json)\n",
                 (unsigned long)p.count, synth_kind_name(p.kind), out, out);
    return CLI_OK;
usage:
    fprintf(stderr, "usage: ssm synth [--kind bone|bean|ellipsoid|torus] [--count N] [--seed S] [--vertices N] [--spacing MM] [--mode-scale F] --out DIR\n");
    return CLI_EUSAGE;
}
