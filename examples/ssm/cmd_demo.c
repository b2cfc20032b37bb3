/* ssm demo: the whole pipeline on data that needs no download, so a newcomer sees it work end
   to end and knows where to look: an anatomy-like synthetic bean population with known
   correspondence (examples/synth.h, the suite's bean family) is written as label volumes and
   run through `ssm build` with every available correspondence method; the report shows each
   method's ground-truth correspondence error next to its compactness, generalisation and
   specificity. When ../shared/data/adrenal/ (or $SHAPEKIT_DATA/adrenal) is present, the first
   masks there are built too. Prints the reports' paths and a short table. */
#define _POSIX_C_SOURCE 200809L
#include "cli.h"
#include "report.h"
#include "synth.h"
#include <dirent.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

int cli_synth_write(const char *cmd, const synth_population_params *p, const char *out, char ***files_out);
void build_print_summary(FILE *f, const rep_build *b);

/* Ground truth of the synthetic population: the correspondence error of each subject (the
   method's point on the template subject carried by the true correspondence, against its point
   on the subject) and the ideal naive reference (true similarity + closest point). */
typedef struct demo_truth { synth_population_params p; } demo_truth;

static int demo_truth_fn(void *user, const char *method, const double *X, const int *ok, size_t K, size_t N, size_t tk,
                         double *corr, double *naive)
{
    const demo_truth *dt = (const demo_truth *)user;
    synth_subject t, s;
    synth_surface st, ss;
    synth_real *tp = (synth_real *)malloc(sizeof(synth_real) * 3 * N), *ip = (synth_real *)malloc(sizeof(synth_real) * 3 * N);
    synth_real *np = (synth_real *)malloc(sizeof(synth_real) * 3 * N);
    double nsum = 0;
    size_t k, i, nn = 0;
    int rc = -1;
    (void)method;
    memset(&t, 0, sizeof t);
    memset(&st, 0, sizeof st);
    if (!tp || !ip || !np || synth_subject_generate(&dt->p, tk, 0, &t) != SYNTH_OK ||
        synth_surface_init(&st, t.verts, t.nv, t.tris, t.nt) != SYNTH_OK) goto done;
    for (i = 0; i < 3 * N; i++) tp[i] = (synth_real)X[3 * N * tk + i];
    for (k = 0; k < K; k++) {
        synth_stats sc, sn;
        if (k == tk || !ok[k]) continue;
        memset(&s, 0, sizeof s);
        memset(&ss, 0, sizeof ss);
        if (synth_subject_generate(&dt->p, k, 0, &s) != SYNTH_OK) continue;
        for (i = 0; i < 3 * N; i++) ip[i] = (synth_real)X[3 * N * k + i];
        if (synth_correspondence_error(&st, s.verts, s.nv, tp, ip, N, NULL, &sc) == SYNTH_OK) corr[k] = sc.mean;
        if (synth_surface_init(&ss, s.verts, s.nv, s.tris, s.nt) == SYNTH_OK &&
            synth_naive_landmarks(&t.truth, &s.truth, &ss, tp, N, np) == SYNTH_OK &&
            synth_correspondence_error(&st, s.verts, s.nv, tp, np, N, NULL, &sn) == SYNTH_OK) { nsum += sn.mean; nn++; }
        synth_surface_free(&ss);
        synth_subject_free(&s);
    }
    *naive = nn ? nsum / (double)nn : NAN;
    rc = 0;
done:
    synth_surface_free(&st);
    synth_subject_free(&t);
    free(tp); free(ip); free(np);
    return rc;
}

static int demo_cmp(const void *a, const void *b) { return strcmp(*(char *const *)a, *(char *const *)b); }

/* The first n label volumes of dir, sorted by name (malloc'd paths); returns their count. */
static size_t demo_list(const char *dir, size_t n, char ***out)
{
    DIR *d = opendir(dir);
    struct dirent *e;
    char **v = NULL;
    size_t m = 0, cap = 0, i;
    *out = NULL;
    if (!d) return 0;
    while ((e = readdir(d)) != NULL) {
        size_t l = strlen(e->d_name);
        char *p;
        if (l < 5 || e->d_name[0] == '.' || !(strstr(e->d_name, ".nii") || strstr(e->d_name, ".nrrd") || strstr(e->d_name, ".mha"))) continue;
        if (m == cap) {
            char **nv = (char **)realloc(v, (cap = cap ? 2 * cap : 64) * sizeof *nv);
            if (!nv) break;
            v = nv;
        }
        p = (char *)malloc(strlen(dir) + l + 2);
        if (!p) break;
        sprintf(p, "%s/%s", dir, e->d_name);
        v[m++] = p;
    }
    closedir(d);
    if (m) qsort(v, m, sizeof *v, demo_cmp);
    for (i = n; i < m; i++) free(v[i]);
    if (m > n) m = n;
    *out = v;
    return m;
}

/* The volumes are rewritten only when the population changed, so a second `ssm demo` resumes
   (ssm build's stamps hold the inputs' modification times). */
static void demo_key(char *buf, size_t n, const synth_population_params *p)
{
    snprintf(buf, n, "synth %d.%d kind %d count %lu seed %llu vertices %lu spacing %.17g\n", SYNTH_VERSION_MAJOR, SYNTH_VERSION_MINOR, p->kind,
             (unsigned long)p->count, (unsigned long long)p->seed, (unsigned long)p->target_vertices, (double)p->spacing[0]);
}

static void demo_mark(const char *vdir, const synth_population_params *p)
{
    char path[4300], key[256], err[256];
    cli_join(path, sizeof path, vdir, ".population", "");
    demo_key(key, sizeof key, p);
    if (cli_write_atomic(path, key, strlen(key), err, sizeof err)) cli_progress("ssm demo: %s: %s\n", path, err);
}

static int demo_reuse(const char *vdir, const synth_population_params *p, char ***files)
{
    char path[4300], key[256], name[128], got[256];
    size_t i;
    FILE *f;
    char **v;
    cli_join(path, sizeof path, vdir, ".population", "");
    demo_key(key, sizeof key, p);
    f = fopen(path, "r");
    if (!f) return 0;
    if (!fgets(got, sizeof got, f) || strcmp(got, key)) { fclose(f); return 0; }
    fclose(f);
    v = (char **)calloc(p->count, sizeof *v);
    if (!v) return 0;
    for (i = 0; i < p->count; i++) {
        FILE *g;
        snprintf(name, sizeof name, "%s_%02lu", synth_kind_name(p->kind), (unsigned long)i);
        v[i] = (char *)malloc(4400);
        if (!v[i] || cli_join(v[i], 4400, vdir, name, ".nii.gz") || !(g = fopen(v[i], "rb"))) break;
        fclose(g);
    }
    if (i < p->count) { size_t j; for (j = 0; j <= i && j < p->count; j++) free(v[j]); free(v); return 0; }
    *files = v;
    return 1;
}

static void demo_usage(FILE *f)
{
    fprintf(f, "usage: ssm demo [--out DIR] [--jobs N] [--count K] [--adrenal N] [--method M,...] [--spacing MM]\n"
               "  The whole pipeline (ssm build) on data that needs no download:\n"
               "    DIR/synthetic/   K (default 8) anatomy-like synthetic bean volumes with known correspondence\n"
               "                     (synth.h's suite, bean family), every correspondence method (gadsm, nicp,\n"
               "                     naive, demons, uniform);\n"
               "                     report.html shows each method's ground-truth correspondence error; flagged\n"
               "                     subjects are excluded in a second build, so it shows the model before and after\n"
               "    DIR/adrenal/     the first N (default 10; 0 = none) masks of ../shared/data/adrenal\n"
               "                     ($SHAPEKIT_DATA/adrenal), gadsm and nicp, when that directory exists\n"
               "  --jobs N: worker processes (default 2). Rerunning reuses what is done (ssm build resumes).\n"
               "  --method M,...: the synthetic build's methods, a comma-separated subset of gadsm,nicp,naive,demons,uniform\n"
               "                  (default all five); --spacing MM: the synthetic volumes' voxel size (default 1 mm).\n"
               "                  A small, quick demo: --count 3 --adrenal 0 --method naive --spacing 2\n");
}

int cmd_demo(int argc, char **argv)
{
    const char *out = "build/demo", *root = getenv("SHAPEKIT_DATA");
    synth_population_params p;
    demo_truth dt;
    build_truth bt;
    build_opts o;
    rep_build b;
    static const char *const all_methods[] = {"gadsm", "nicp", "naive", "demons", "uniform", NULL};
    const char *methods[5];
    size_t i, K = 8, jobs = 2, n_adr = 10, na = 0, nm = 0;
    double spacing = 1;
    const char *mstr = NULL;
    int a, rc = CLI_OK, r;
    char sdir[4096], vdir[4200], adir[4096], data[4096], **vols = NULL, **adr = NULL, cmdline[9600], mlist[64] = "";
    for (a = 0; a < argc; a++) {
        if (!strcmp(argv[a], "--method") && a + 1 < argc) { mstr = argv[++a]; continue; }
        if (!strcmp(argv[a], "--spacing") && a + 1 < argc) {
            if (cli_parse_double("--spacing", argv[++a], &spacing)) return CLI_EUSAGE;
            if (spacing < 0.25 || spacing > 4) { fprintf(stderr, "ssm demo: --spacing expects a voxel size in [0.25, 4] mm, got '%s'\n", argv[a]); return CLI_EUSAGE; }
            continue;
        }
        if (!strcmp(argv[a], "--out") && a + 1 < argc) out = argv[++a];
        else if (!strcmp(argv[a], "--jobs") && a + 1 < argc) { if (cli_parse_size("--jobs", argv[++a], &jobs, 1, 256)) return CLI_EUSAGE; }
        else if (!strcmp(argv[a], "--count") && a + 1 < argc) { if (cli_parse_size("--count", argv[++a], &K, 3, 1000)) return CLI_EUSAGE; }
        else if (!strcmp(argv[a], "--adrenal") && a + 1 < argc) { if (cli_parse_size("--adrenal", argv[++a], &n_adr, 0, 100000)) return CLI_EUSAGE; }
        else if (!strcmp(argv[a], "--quiet")) continue;
        else if (!strcmp(argv[a], "--help") || !strcmp(argv[a], "-h")) { demo_usage(stdout); return CLI_OK; }
        else { fprintf(stderr, "ssm demo: unknown or incomplete option %s\n", argv[a]); demo_usage(stderr); return CLI_EUSAGE; }
    }
    if (mstr) {   /* after every option is read, so an unknown option is reported first */
        const char *q = mstr;
        while (*q) {
            size_t l = strcspn(q, ","), j;
            for (j = 0; all_methods[j] && (strlen(all_methods[j]) != l || strncmp(all_methods[j], q, l)); j++) {}
            if (!all_methods[j]) {
                fprintf(stderr, "ssm demo: --method expects a comma-separated subset of gadsm,nicp,naive,demons,uniform, got '%s'\n", mstr);
                demo_usage(stderr); return CLI_EUSAGE;
            }
            for (i = 0; i < nm && methods[i] != all_methods[j]; i++) {}
            if (i == nm) methods[nm++] = all_methods[j];
            q += l;
            if (*q == ',') q++;
        }
        if (!nm) { fprintf(stderr, "ssm demo: --method expects at least one method\n"); demo_usage(stderr); return CLI_EUSAGE; }
    }
    if (cli_join(sdir, sizeof sdir, out, "synthetic", "") || cli_join(vdir, sizeof vdir, sdir, "volumes", "") || cli_mkdirs(vdir)) {
        fprintf(stderr, "ssm demo: %s: cannot create directory\n", out);
        return CLI_EFAIL;
    }
    /* 1. the synthetic population: the suite's bean family (per-axis sizes of 12% sd, local modes
       of several mm, poses up to 20 degrees), its first report seed */
    if (synth_suite_population(SYNTH_SUITE_BEAN, synth_suite_seed(SYNTH_SPLIT_REPORT, 0), &p) != SYNTH_OK) return CLI_EFAIL;
    p.count = K;
    p.spacing[0] = p.spacing[1] = p.spacing[2] = (synth_real)spacing;
    if (!nm) for (nm = 0; all_methods[nm]; nm++) methods[nm] = all_methods[nm];
    for (i = 0; i < nm; i++) snprintf(mlist + strlen(mlist), sizeof mlist - strlen(mlist), "%s%s", i ? "," : "", methods[i]);
    if (demo_reuse(vdir, &p, &vols)) {
        cli_progress("ssm demo: 1/3 reusing the %lu synthetic bean label volumes in %s\n", (unsigned long)K, vdir);
    } else {
        cli_progress("ssm demo: 1/3 writing %lu synthetic bean label volumes with known correspondence -> %s\n", (unsigned long)K, vdir);
        if (cli_synth_write("demo", &p, vdir, &vols)) return CLI_EFAIL;
        demo_mark(vdir, &p);
    }
    dt.p = p;
    bt.fn = demo_truth_fn; bt.user = &dt;
    memset(&o, 0, sizeof o);
    o.out = sdir; o.jobs = jobs; o.samples = 1000; o.extra = "";
    for (i = 0; i < nm; i++) o.methods[i] = methods[i];
    o.n_methods = nm;
    o.inputs = vols; o.n_inputs = K; o.truth = &bt;
    o.title = "ssm demo: synthetic beans with known correspondence";
    snprintf(cmdline, sizeof cmdline, "ssm build --method %s --jobs %lu --out %s %s/*.nii.gz", mlist, (unsigned long)jobs, sdir, vdir);
    o.command = cmdline;
    cli_progress("ssm demo: 2/3 %s\n", cmdline);
    r = build_run(&o, &b);
    {   /* the flagged subjects: build again without them (nothing is corresponded again), so the
           report shows the model before and after, as `ssm build --exclude` does */
        char *ex[64], exl[1024] = "";
        size_t ne = 0, m, k, j;
        for (m = 0; m < b.n_methods; m++)
            for (k = 0; k < b.m[m].K && ne < 64; k++) {
                const rep_subject *s = &b.m[m].subj[k];
                int dup = 0;
                if (!s->ok || !s->flags[0]) continue;
                for (j = 0; j < ne; j++) dup |= !strcmp(ex[j], s->name);
                if (!dup && (ex[ne] = (char *)malloc(strlen(s->name) + 1)) != NULL) { strcpy(ex[ne], s->name); ne++; }
            }
        if (ne && ne + 3 <= K) {
            build_summary_free(&b);
            for (j = 0; j < ne; j++) snprintf(exl + strlen(exl), sizeof exl - strlen(exl), " --exclude %s", ex[j]);
            snprintf(cmdline, sizeof cmdline, "ssm build --method %s --jobs %lu%s --out %s %s/*.nii.gz", mlist, (unsigned long)jobs, exl, sdir, vdir);
            cli_progress("ssm demo: flagged subjects found; the model again without them: %s\n", cmdline);
            o.exclude = ex; o.n_exclude = ne;
            r = build_run(&o, &b);
            o.exclude = NULL; o.n_exclude = 0;
        }
        for (j = 0; j < ne; j++) free(ex[j]);
    }
    if (r != CLI_OK) rc = r;
    printf("\nSynthetic beans (K = %lu, known correspondence; template %s):\n", (unsigned long)K, vols[0]);
    build_print_summary(stdout, &b);
    printf("report: %s/report.html\n", sdir);
    build_summary_free(&b);
    /* 2. real adrenal masks, when present */
    snprintf(data, sizeof data, "%s/adrenal", root && *root ? root : "../shared/data");
    if (n_adr) na = demo_list(data, n_adr, &adr);
    if (na >= 3) {
        cli_join(adir, sizeof adir, out, "adrenal", "");
        memset(&o, 0, sizeof o);
        /* the masks mix left and right glands (../shared/data/README): --reflect auto (40 masks,
           gadsm: S(10) 1.98 -> 1.68 mm, G(10) 0.82 either way; docs/ground_truth.md) */
        o.out = adir; o.jobs = jobs; o.samples = 1000; o.extra = "--reflect auto";
        o.methods[0] = "gadsm"; o.methods[1] = "nicp"; o.n_methods = 2;
        o.inputs = adr; o.n_inputs = na;
        o.title = "ssm demo: CT adrenal masks";
        snprintf(cmdline, sizeof cmdline, "ssm build --method gadsm,nicp --correspond-options \"--reflect auto\" --jobs %lu --out %s (the first %lu masks of %s)", (unsigned long)jobs,
                 adir, (unsigned long)na, data);
        o.command = cmdline;
        cli_progress("ssm demo: 3/3 %s\n", cmdline);
        r = build_run(&o, &b);
        if (r != CLI_OK) rc = r;
        printf("\nAdrenal masks (K = %lu of %s):\n", (unsigned long)na, data);
        build_print_summary(stdout, &b);
        printf("report: %s/report.html\n", adir);
        build_summary_free(&b);
    } else {
        if (!n_adr) cli_progress("ssm demo: 3/3 skipped (--adrenal 0)\n");
        else cli_progress("ssm demo: 3/3 skipped: no label volumes in %s (real data is optional)\n", data);
    }
    printf("\nOpen the report(s) in a browser; meshes (VTK, per-vertex variance scalars) are in each method's directory.\n");
    for (i = 0; i < K; i++) free(vols[i]);
    for (i = 0; i < na; i++) free(adr[i]);
    free(vols); free(adr);
    return rc;
}
