/* The seed method end to end against ground truth (issue 6, item 3): `ssm correspond --method
   gadsm` ($SSM, default build/ssm) on a small synthetic bean population with known
   correspondence (examples/synth.h), 1 mm voxels. Asserts that
     - the mean surface error (distance of output vertices to each subject's true surface) is
       below 0.5 mm, and
     - the mean correspondence error (the method's landmarks on the template subject carried to
       each subject by the true correspondence, compared with its landmarks there) is below that
       of the naive reference "ideal similarity alignment + closest point" (synth_naive_landmarks,
       from the same template landmarks).
   The full measurement (20 subjects, bone and bean, NICP, speed, real data) is
   bench/bench_correspondence.c.
   History (this file was tests/pending_correspondence.c, outside `make test`, while it failed):
   with GMM-L2 affine placement on 500-point random subsets, correspondence 3.8-5.2 mm vs naive
   2.67 mm. The subsets were the main culprit, by their size: on near-identical beans
   (mode_scale 0.01) that placement put the template 2-9 mm off (naive 0.014 mm); 1500
   grid-stratified points (about as good as 3000 random ones, see examples/ssm/cli.h), with
   GMM-L2 similarity over 1, 0.5, 0.3, 0.2 and non-rigid ICP before the evolution
   (2026-12-12 11:00 UTC): surface 0.093 mm, correspondence 2.149 mm vs naive 2.669 mm (3 of 4
   subjects beat it; bean1 4.19 vs 1.62); NICP on the DUAL form (11:45 UTC): 2.170 mm. On the bench's 20 beans (template nearest the mean)
   gadsm is still 1.5x the naive reference: this population is the smaller one, not
   proof that gadsm beats pose alone in general.
   The same 5 subjects run under the sanitizers (3 subjects gave 2 evaluated pairs, too few:
   2.68 vs 2.34 mm). */
#define _POSIX_C_SOURCE 200809L
#include "test_util.h"
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

static void *t_malloc(size_t n) { return test_malloc(n); }
static void t_free(void *p) { test_free(p); }
#define SYNTH_MALLOC(n, u) ((void)(u), t_malloc(n))
#define SYNTH_FREE(p, u) ((void)(u), t_free(p))
#define SYNTH_IMPLEMENTATION
#include "synth.h"
#define SHAPE_IO_MALLOC(n, u) ((void)(u), t_malloc(n))
#define SHAPE_IO_FREE(p, u) ((void)(u), t_free(p))
#define SHAPE_IO_IMPLEMENTATION
#include "shape_io.h"

#define NSUBJ 5

static char g_dir[256];

/* Under valgrind and the sanitizers the tool's placement works on smaller subsets
   (tu_small_placement, test_util.h): at the defaults this binary did not finish in 37 minutes
   under memcheck. Every stage still runs (grooming, placement with its starts, turn search,
   NICP, evolution, the groupwise round), on the same populations and with the same assertions;
   measured plain with these settings (2026-12-17): suite 1.23 mm vs naive 3.15 mm, similar
   shapes 0.25 mm. */
static void small_placement(void)
{
    if (tu_small_placement()) print_message("  %s mode: placement subsets 500/200, turn search +-8 deg\n", tu_valgrind() ? "valgrind" : "sanitizer");
}

static int setup(void **state)
{
    (void)state;
    small_placement();
    snprintf(g_dir, sizeof g_dir, "/tmp/shapekit_corr_%ld", (long)getpid());
    return mkdir(g_dir, 0777) == 0 ? 0 : -1;
}
static int teardown(void **state)
{
    char cmd[400];
    (void)state;
    snprintf(cmd, sizeof cmd, "rm -rf %s", g_dir);
    return system(cmd) == -1;
}

static void write_volume(const char *path, const synth_subject *s)
{
    sio_volume v;
    sio_error e;
    size_t k, n;
    memset(&v, 0, sizeof v);
    v.nx = s->dims[0]; v.ny = s->dims[1]; v.nz = s->dims[2];
    n = v.nx * v.ny * v.nz;
    v.data = (float *)test_malloc(n * sizeof(float));
    assert_non_null(v.data);
    for (k = 0; k < n; k++) v.data[k] = s->labels[k];
    for (k = 0; k < 3; k++) { v.spacing[k] = s->spacing[k]; v.origin[k] = s->origin[k]; }
    v.direction[0] = v.direction[4] = v.direction[8] = 1;
    assert_int_equal(sio_write_nifti_file(path, &v, 2, 1, &e), SIO_OK);
    test_free(v.data);
}

/* "template": "<path>" from qc.json. */
static void qc_template(const char *qc, char *out, size_t n)
{
    const char *p = strstr(qc, "\"template\":");
    size_t k = 0;
    out[0] = 0;
    if (!p) return;
    p = strchr(p + 11, '"');
    if (!p) return;
    for (p++; *p && *p != '"' && k + 1 < n; p++) {
        if (*p == '\\' && p[1]) p++;
        out[k++] = *p;
    }
    out[k] = 0;
}

/* Runs cmd (a shell line), asserts exit status 0, returns odir/qc.json's bytes (caller frees). */
static unsigned char *run_ok_read_qc(const char *cmd, const char *odir)
{
    char path[400];
    size_t qn;
    unsigned char *qc;
    int st = system(cmd);
    assert_true(st != -1 && WIFEXITED(st));
    assert_int_equal(WEXITSTATUS(st), 0);
    snprintf(path, sizeof path, "%s/qc.json", odir);
    qc = tu_read_file(path, &qn);
    assert_non_null(qc);
    return qc;
}

/* Runs gadsm on subjects 0..ns-1 of a bean population (template subject 0) and returns the mean
   surface, correspondence and naive-reference errors over the non-template subjects. */
static void run_population(const synth_population_params *pp, size_t ns, const char *tag, const char *extra, double *surf_out,
                           double *corr_out, double *naive_out)
{
    synth_population_params p = *pp;
    synth_subject subj[NSUBJ];
    synth_surface surf[NSUBJ];
    sio_mesh out[NSUBJ];
    char vol[NSUBJ][300], cmd[4096], odir[300], path[400], tmpl[400];
    size_t i, t = NSUBJ, k, n_eval = 0;
    double surf_err = 0, corr_err = 0, naive_err = 0;
    unsigned char *qc;
    assert_true(ns >= 2 && ns <= NSUBJ);
    for (i = 0; i < ns; i++) {
        assert_int_equal(synth_subject_generate(&p, i, 1, &subj[i]), SYNTH_OK);
        snprintf(vol[i], sizeof vol[i], "%s/%s%lu.nii.gz", g_dir, tag, (unsigned long)i);
        write_volume(vol[i], &subj[i]);
        assert_int_equal(synth_surface_init(&surf[i], subj[i].verts, subj[i].nv, subj[i].tris, subj[i].nt), SYNTH_OK);
    }
    snprintf(odir, sizeof odir, "%s/gadsm_%s", g_dir, tag);
    k = (size_t)snprintf(cmd, sizeof cmd, "%s correspond --method gadsm --quiet %s --template %s --out %s", tu_ssm_bin(), extra, vol[0], odir);
    for (i = 0; i < ns; i++) k += (size_t)snprintf(cmd + k, sizeof cmd - k, " %s", vol[i]);
    snprintf(cmd + k, sizeof cmd - k, " >%s/log.txt 2>&1", g_dir);
    qc = run_ok_read_qc(cmd, odir);
    qc_template((const char *)qc, tmpl, sizeof tmpl);
    free(qc);
    for (i = 0; i < ns; i++)
        if (!strcmp(tmpl, vol[i])) t = i;
    assert_true(t < ns); /* the template is one of the inputs (the one passed) */
    for (i = 0; i < ns; i++) {
        sio_error e;
        snprintf(path, sizeof path, "%s/%s%lu.vtk", odir, tag, (unsigned long)i);
        assert_int_equal(sio_read_mesh_file(&out[i], path, &e), SIO_OK);
        assert_int_equal(out[i].nv, out[t].nv);
        assert_true(out[i].nv > 100);
    }
    {
        size_t n = out[t].nv;
        synth_real *tp = (synth_real *)test_malloc(sizeof(synth_real) * 3 * n);
        synth_real *ip = (synth_real *)test_malloc(sizeof(synth_real) * 3 * n);
        synth_real *np = (synth_real *)test_malloc(sizeof(synth_real) * 3 * n);
        for (k = 0; k < 3 * n; k++) tp[k] = (synth_real)out[t].v[k];
        for (i = 0; i < ns; i++) {
            synth_stats s_surf, s_corr, s_naive;
            if (i == t) continue;
            for (k = 0; k < 3 * n; k++) ip[k] = (synth_real)out[i].v[k];
            assert_int_equal(synth_distance_stats(&surf[i], ip, n, NULL, &s_surf), SYNTH_OK);
            assert_int_equal(synth_correspondence_error(&surf[t], subj[i].verts, subj[i].nv, tp, ip, n, NULL, &s_corr), SYNTH_OK);
            assert_int_equal(synth_naive_landmarks(&subj[t].truth, &subj[i].truth, &surf[i], tp, n, np), SYNTH_OK);
            assert_int_equal(synth_correspondence_error(&surf[t], subj[i].verts, subj[i].nv, tp, np, n, NULL, &s_naive), SYNTH_OK);
            print_message("  %s%lu: surface %.3f mm, correspondence %.3f mm, naive reference %.3f mm\n",
                          tag, (unsigned long)i, s_surf.mean, s_corr.mean, s_naive.mean);
            surf_err += s_surf.mean; corr_err += s_corr.mean; naive_err += s_naive.mean;
            n_eval++;
        }
        test_free(tp); test_free(ip); test_free(np);
    }
    for (i = 0; i < ns; i++) { sio_mesh_free(&out[i]); synth_surface_free(&surf[i]); synth_subject_free(&subj[i]); }
    assert_int_equal(n_eval, ns - 1);
    surf_err /= (double)n_eval; corr_err /= (double)n_eval; naive_err /= (double)n_eval;
    print_message("  mean over %lu subjects: surface %.3f mm, correspondence %.3f mm, naive reference %.3f mm\n",
                  (unsigned long)n_eval, surf_err, corr_err, naive_err);
    *surf_out = surf_err; *corr_out = corr_err; *naive_out = naive_err;
}

static void run_beans(double mode_scale, size_t ns, const char *tag, double *surf_out, double *corr_out, double *naive_out)
{
    synth_population_params p;
    memset(&p, 0, sizeof p);
    p.kind = SYNTH_BEAN; p.count = NSUBJ; p.seed = 606; p.target_vertices = 10000; p.mode_scale = mode_scale;
    /* the pairwise pipeline only (these two guard it; the groupwise default is the suite test's) */
    run_population(&p, ns, tag, "--groupwise 0", surf_out, corr_out, naive_out);
}

/* The assertion: surface error below 0.5 mm, correspondence below the naive reference. */
static void test_gadsm_beats_naive(void **state)
{
    double se, ce, ne;
    (void)state;
    if (tu_sanitized()) {
        /* the pairwise pipeline runs under the sanitizers as the first pass of the suite test
           and in test_cli; the quality assertion here is the plain and float builds' */
        print_message("  skipped under the sanitizers (the suite test runs the same pairwise stages)\n");
        skip();
    }
    run_beans(2.0, NSUBJ, "bean", &se, &ce, &ne);
    assert_true(se < 0.5);
    assert_true(ce < ne);
}

/* Nearly identical shapes (mode_scale 0.01: the subjects differ by a similarity and voxelisation
   only): the correspondence must be close to exact. The GMM-L2 placement on 500-point random
   subsets failed this (4.5 mm, naive 0.014 mm); now 0.13 mm (2026-12-12, 2 subjects). */
static void test_gadsm_similar_shapes(void **state)
{
    double se, ce, ne;
    (void)state;
    run_beans(0.01, 3, "same", &se, &ce, &ne);
    assert_true(se < 0.3);
    assert_true(ce < 0.5);
}

/* Issue 21: a small population of the anatomy-like suite (synth.h: per-axis sizes of 12% sd, local
   modes of several mm, poses up to 20 degrees, a random orientation of the population): the bean
   family at the first tune seed, 5 of its subjects, truth at 10k vertices. Correspondence must be
   below the ideal naive reference (true similarity + closest point). Measured 2026-12-17 on the
   8-subject population: 1.40 mm vs 3.20 mm (ratio 0.44); shapekit 0.2's placement gave 3.52 mm. */
static void test_gadsm_suite_bean(void **state)
{
    synth_population_params p;
    double se, ce, ne;
    (void)state;
    assert_int_equal(synth_suite_population(SYNTH_SUITE_BEAN, synth_suite_seed(SYNTH_SPLIT_TUNE, 0), &p), SYNTH_OK);
    p.target_vertices = 10000;
    run_population(&p, NSUBJ, "suite", "", &se, &ce, &ne);
    assert_true(se < 0.5);
    assert_true(ce < ne);
}

/* "reflected": true|false of the subject record whose "name" is name in qc.json; -1 when absent.
   The record's two placement fits into ch (as given, mirrored). */
static int qc_reflected(const char *qc, const char *name, double ch[2])
{
    char key[300];
    const char *p, *r, *c;
    snprintf(key, sizeof key, "\"name\": \"%s\"", name);
    if (!(p = strstr(qc, key))) return -1;
    if (!(r = strstr(p, "\"reflected\": "))) return -1;
    if ((c = strstr(p, "\"reflection_chamfer_mm\": [")) != NULL) sscanf(c + 26, "%lf, %lf", &ch[0], &ch[1]);
    return !strncmp(r + 13, "true", 4);
}

/* --reflect auto and --reflect FILE (populations of left and right organs): a bone-like subject and its mirror image
   (the label array reversed along x: a left femur made right; the bone's offset head and unequal
   condyles make it chiral, no rotation maps one onto the other). gadsm mirrors the right one back
   (its volume mid-plane: the same array again), so its output equals the unmirrored subject's;
   naive mirrors about the surface centroid, so its output is the unmirrored one's up to a shift
   along x. Without --reflect the mirror image is corresponded wrongly (outputs far apart). */
static void test_reflect_left_right(void **state)
{
    synth_population_params p;
    synth_subject s[2];
    sio_mesh m[3];
    sio_error e;
    char vol[3][300], odir[300], cmd[2400], path[400];
    const char *method[4] = {"gadsm", "naive", "naive", "naive"};
    char list[300], flag[400];
    size_t i, k, x, yz, nx;
    int mth;
    (void)state;
    memset(&p, 0, sizeof p);
    p.kind = SYNTH_BONE; p.count = 2; p.seed = 77; p.target_vertices = 2562; p.mode_scale = 1.0;
    for (i = 0; i < 2; i++) {
        assert_int_equal(synth_subject_generate(&p, i, 1, &s[i]), SYNTH_OK);
        snprintf(vol[i], sizeof vol[i], "%s/lr%lu.nii.gz", g_dir, (unsigned long)i);
        write_volume(vol[i], &s[i]);
    }
    nx = s[1].dims[0];
    for (yz = 0; yz < s[1].dims[1] * s[1].dims[2]; yz++)
        for (x = 0; x < nx / 2; x++) {
            unsigned char t = s[1].labels[yz * nx + x];
            s[1].labels[yz * nx + x] = s[1].labels[yz * nx + nx - 1 - x]; s[1].labels[yz * nx + nx - 1 - x] = t;
        }
    snprintf(vol[2], sizeof vol[2], "%s/lr1_mirrored.nii.gz", g_dir);
    write_volume(vol[2], &s[1]);
    /* --reflect FILE: the inputs to mirror by name (a comment and a path-like line too) */
    snprintf(list, sizeof list, "%s/mirror.txt", g_dir);
    {
        FILE *f = fopen(list, "w");
        assert_non_null(f);
        fprintf(f, "# the right-side subjects\n\n  %s/elsewhere/lr1_mirrored.nii.gz  \n", g_dir);
        fclose(f);
    }
    /* a name that is no input's: a usage error before anything runs */
    {
        char bad[300];
        int st;
        FILE *f;
        snprintf(bad, sizeof bad, "%s/mirror_bad.txt", g_dir);
        f = fopen(bad, "w");
        assert_non_null(f);
        fprintf(f, "lr1_mirrored\nlr7\n");
        fclose(f);
        snprintf(cmd, sizeof cmd, "%s correspond --method naive --reflect %s --quiet --out %s/lr_bad %s %s >%s/lr_bad.log 2>&1",
                 tu_ssm_bin(), bad, g_dir, vol[0], vol[2], g_dir);
        st = system(cmd);
        assert_true(st != -1 && WIFEXITED(st) && WEXITSTATUS(st) == 2);
        snprintf(path, sizeof path, "%s/lr_bad.log", g_dir);
        {
            size_t n;
            char *log = (char *)tu_read_file(path, &n);
            assert_non_null(log);
            assert_non_null(strstr(log, "line 2: lr7 is not the name of any input"));
            free(log);
        }
    }
    /* under the sanitizers the control run without --reflect (naive, no new code) is left out */
    int sanitized = tu_sanitized();
    for (mth = 0; mth < 4; mth++) {
        unsigned char *qc;
        double ch0[2] = {0, 0}, ch1[2] = {0, 0}, shift = 0, dev = 0, mx = 0;
        if (sanitized && mth == 2) continue;
        snprintf(odir, sizeof odir, "%s/lr_%s%d", g_dir, method[mth], mth);
        snprintf(flag, sizeof flag, "--reflect %s", mth < 2 ? "auto" : list);
        snprintf(cmd, sizeof cmd, "%s correspond --method %s %s --groupwise 0 --quiet --template %s --out %s %s %s %s >%s/lr.log 2>&1",
                 tu_ssm_bin(), method[mth], mth == 2 ? "" : flag, vol[0], odir, vol[0], vol[1], vol[2], g_dir);
        qc = run_ok_read_qc(cmd, odir);
        if (mth == 2) {   /* without --reflect: no such field, and the mirror image is not found */
            assert_int_equal(qc_reflected((const char *)qc, "lr1_mirrored", ch1), -1);
            goto outputs;
        }
        assert_int_equal(qc_reflected((const char *)qc, "lr0", ch0), 0);
        assert_int_equal(qc_reflected((const char *)qc, "lr1", ch0), 0);
        assert_int_equal(qc_reflected((const char *)qc, "lr1_mirrored", ch1), 1);
        if (mth < 2) assert_true(ch0[0] < ch0[1] && ch1[1] < ch1[0]);   /* each choice by a lower fit distance */
        else assert_non_null(strstr((const char *)qc, "\"reflection_source\": \"list\""));   /* the list's choice */
        assert_non_null(strstr((const char *)qc, "\"reflection_matrix\""));
    outputs:
        free(qc);
        for (i = 0; i < 3; i++) {
            snprintf(path, sizeof path, "%s/%s.vtk", odir, i == 0 ? "lr0" : i == 1 ? "lr1" : "lr1_mirrored");
            assert_int_equal(sio_read_mesh_file(&m[i], path, &e), SIO_OK);
        }
        assert_int_equal(m[1].nv, m[2].nv);
        for (k = 0; k < m[1].nv; k++) shift += (m[2].v[3 * k] - m[1].v[3 * k]) / (double)m[1].nv;
        for (k = 0; k < m[1].nv; k++) {
            double dx = m[2].v[3 * k] - m[1].v[3 * k] - shift, dy = m[2].v[3 * k + 1] - m[1].v[3 * k + 1], dz = m[2].v[3 * k + 2] - m[1].v[3 * k + 2];
            double d = sqrt(dx * dx + dy * dy + dz * dz);
            dev += d / (double)m[1].nv; if (d > mx) mx = d;
        }
        print_message("  %s%s: mirrored subject's output vs the subject's: shift %.3f mm along x, then mean %.4f / max %.4f mm apart\n",
                      method[mth], mth < 2 ? " --reflect auto" : mth == 3 ? " --reflect FILE" : "", shift, dev, mx);
        if (mth == 0) assert_true(fabs(shift) < 0.05);   /* the same array: no shift */
        if (mth != 2) assert_true(dev < 0.6);   /* measured 0.37 (gadsm), 0.48 mm (naive): the surfaces' triangulations differ */
        else assert_true(dev > 3.0);
        for (i = 0; i < 3; i++) sio_mesh_free(&m[i]);
    }
    for (i = 0; i < 2; i++) synth_subject_free(&s[i]);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_gadsm_suite_bean),
        cmocka_unit_test(test_gadsm_beats_naive),
        cmocka_unit_test(test_gadsm_similar_shapes),
        cmocka_unit_test(test_reflect_left_right),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
