/* Cohort scale (issue 20), end to end through the ssm tool ($SSM, else build/ssm): ssm template +
   per-subject ssm correspond give the all-at-once run's bytes; ssm gram shards merged by ssm model
   --merge give the single-process model (ssm model --reference) to 1e-9 relative; a missing,
   corrupt, truncated, foreign or killed shard is refused with its name and nothing is written. */
#define _POSIX_C_SOURCE 200809L
#define _XOPEN_SOURCE 700   /* realpath */
#include "test_util.h"
#define SSM_PCA_IMPLEMENTATION
#include "ssm_pca.h"
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

static char g_dir[256];
static const char *ssm_bin(void) { const char *s = getenv("SSM"); return s && *s ? s : "build/ssm"; }

/* sh -c "cd g_dir && <ssm> args"; stderr kept in g_dir/err.txt (into *err when asked); exit status */
static int sh(const char *args, char **err)
{
    char cmd[16384], ef[400];
    size_t n;
    int st;
    snprintf(ef, sizeof ef, "%s/err.txt", g_dir);
    snprintf(cmd, sizeof cmd, "cd %s && %s >/dev/null 2>%s", g_dir, args, ef);
    st = system(cmd);
    if (err) { *err = (char *)tu_read_file(ef, &n); if (!*err) *err = strdup(""); }
    return st == -1 ? -1 : WIFEXITED(st) ? WEXITSTATUS(st) : 128 + (WIFSIGNALED(st) ? WTERMSIG(st) : 0);
}

/* "<ssm> " + args */
static int ssm(const char *args, char **err)
{
    char c[16000];
    char *abs = realpath(ssm_bin(), NULL);
    snprintf(c, sizeof c, "%s %s", abs ? abs : ssm_bin(), args);
    free(abs);
    return sh(c, err);
}

static int exists(const char *rel)
{
    char p[600];
    struct stat st;
    snprintf(p, sizeof p, "%s/%s", g_dir, rel);
    return stat(p, &st) == 0;
}

static int same_bytes(const char *a, const char *b)
{
    char pa[600], pb[600];
    size_t na = 0, nb = 0;
    unsigned char *x, *y;
    int same;
    snprintf(pa, sizeof pa, "%s/%s", g_dir, a);
    snprintf(pb, sizeof pb, "%s/%s", g_dir, b);
    x = tu_read_file(pa, &na); y = tu_read_file(pb, &nb);
    same = x && y && na == nb && !memcmp(x, y, na);
    free(x); free(y);
    return same;
}

static int setup(void **state)
{
    char *abs;
    (void)state;
    snprintf(g_dir, sizeof g_dir, "/tmp/shapekit_scale_%ld", (long)getpid());
    mkdir(g_dir, 0777);
    abs = realpath(ssm_bin(), NULL);
    if (!abs) { fprintf(stderr, "test_scale: no ssm tool at %s (set SSM)\n", ssm_bin()); return -1; }
    free(abs);
    /* 24 corresponded beans (true surfaces, random poses) for the model tests */
    return ssm("synth --kind bean --count 24 --seed 5 --quiet --out pop", NULL) == 0 ? 0 : -1;
}

static int teardown(void **state)
{
    char c[400];
    (void)state;
    snprintf(c, sizeof c, "rm -rf %s", g_dir);
    return system(c) == 0 ? 0 : -1;
}

/* ---- slice 1: template + per-subject correspondence --------------------------------------- */

/* Under valgrind and the sanitizers (SHAPEKIT_VALGRIND / SHAPEKIT_SANITIZED) the naive runs here go without the turn search and with
   smaller placement subsets (SSM_PLACE_POINTS/SSM_PLACE_SCREEN, place.c's hooks): at the normal
   options this test is 27 s of CPU plain, the curvature-guided turn and the 1500-point placement
   nearly all of it, far beyond valgrind's budget. What it checks is unchanged: the template
   file plus one subject at a time gives the all-at-once run's bytes, and a template records its
   options (the refusal is then of the default options, the turn search being the difference).
   The turn search and the default placement run under valgrind in test_cli's and
   test_correspondence's gadsm runs. */
static int small_runs(void) { return tu_valgrind() || tu_sanitized(); }   /* and under the sanitizers (make test's time) */
static const char *tpl_opts(void) { return small_runs() ? "--no-turn-search " : ""; }
static const char *tpl_other(void) { return small_runs() ? "" : "--no-turn-search "; }

static void test_template_per_subject_bytes(void **st)
{
    char *err = NULL, c[4000];
    int k;
    (void)st;
    if (small_runs()) {
        setenv("SSM_PLACE_POINTS", "500", 1);
        setenv("SSM_PLACE_SCREEN", "200", 1);
        print_message("  %s mode: naive runs with --no-turn-search, 500/200-point placement subsets\n", tu_valgrind() ? "valgrind" : "sanitizer");
    }
    assert_int_equal(ssm("synth --kind bean --count 3 --seed 11 --spacing 1.5 --quiet --out vols", NULL), 0);
    /* the all-at-once run (naive: no groupwise round by default) */
    snprintf(c, sizeof c, "correspond --method naive %s--quiet --out all vols/bean_00.nii.gz vols/bean_01.nii.gz vols/bean_02.nii.gz", tpl_opts());
    assert_int_equal(ssm(c, &err), 0);
    free(err);
    snprintf(c, sizeof c, "template --method naive %s--quiet --out T vols/bean_00.nii.gz vols/bean_01.nii.gz vols/bean_02.nii.gz", tpl_opts());
    assert_int_equal(ssm(c, &err), 0);
    free(err);
    assert_true(exists("T"));
    assert_false(exists("T.work"));
    for (k = 0; k < 3; k++) {
        char a[64], b[64];
        snprintf(c, sizeof c, "correspond --method naive %s--quiet --template T --out one/bean_%02d vols/bean_%02d.nii.gz", tpl_opts(), k, k);
        assert_int_equal(ssm(c, &err), 0);
        free(err);
        snprintf(a, sizeof a, "all/bean_%02d.vtk", k);
        snprintf(b, sizeof b, "one/bean_%02d/bean_%02d.vtk", k, k);
        assert_true(same_bytes(a, b));
    }
    /* T records its options: another option set is refused (exit 2), naming both */
    snprintf(c, sizeof c, "correspond --method naive %s--quiet --template T --out x vols/bean_00.nii.gz", tpl_other());
    assert_int_equal(ssm(c, &err), 2);
    assert_non_null(strstr(err, "other options"));
    free(err);
    assert_int_equal(ssm("correspond --method nicp --quiet --template T --out x vols/bean_00.nii.gz", &err), 2);
    free(err);
    /* the population-dependent stages are refused with a template file */
    snprintf(c, sizeof c, "correspond --method naive %s--groupwise 1 --quiet --template T --out x vols/bean_00.nii.gz", tpl_opts());
    assert_int_equal(ssm(c, &err), 2);
    assert_non_null(strstr(err, "--groupwise"));
    free(err);
    assert_false(exists("x/bean_00.vtk"));
    /* a template whose input changed since is refused, naming it */
    assert_int_equal(sh("mkdir -p v2 && cp vols/bean_00.nii.gz vols/bean_01.nii.gz v2/", NULL), 0);
    snprintf(c, sizeof c, "template --method naive %s--quiet --out T2 v2/bean_00.nii.gz v2/bean_01.nii.gz", tpl_opts());
    assert_int_equal(ssm(c, &err), 0);
    free(err);
    assert_int_equal(sh("cp vols/bean_02.nii.gz v2/bean_00.nii.gz", NULL), 0);
    snprintf(c, sizeof c, "correspond --method naive %s--quiet --template T2 --out y vols/bean_01.nii.gz", tpl_opts());
    assert_int_equal(ssm(c, &err), 1);
    assert_non_null(strstr(err, "changed since"));
    free(err);
    /* a truncated template file */
    assert_int_equal(sh("head -c 40 T > T3", NULL), 0);
    snprintf(c, sizeof c, "correspond --method naive %s--quiet --template T3 --out y vols/bean_01.nii.gz", tpl_opts());
    assert_int_equal(ssm(c, &err), 1);
    assert_non_null(strstr(err, "T3"));
    free(err);
    assert_int_equal(ssm("template --method spharm --quiet --out T4 vols/bean_00.nii.gz vols/bean_01.nii.gz", &err), 2);
    free(err);
    if (small_runs()) { unsetenv("SSM_PLACE_POINTS"); unsetenv("SSM_PLACE_SCREEN"); }
}

/* ---- slice 2: shards merged = single process --------------------------------------------- */

static void models_close(const char *a, const char *b, double rel)
{
    char pa[600], pb[600];
    ssm_model x, y;
    size_t i, j, D;
    double nm = 0, dm = 0;
    snprintf(pa, sizeof pa, "%s/%s", g_dir, a);
    snprintf(pb, sizeof pb, "%s/%s", g_dir, b);
    memset(&x, 0, sizeof x); memset(&y, 0, sizeof y);
    assert_int_equal(ssm_model_load_file(&x, pa, NULL), SSM_OK);
    assert_int_equal(ssm_model_load_file(&y, pb, NULL), SSM_OK);
    assert_int_equal(x.n_points, y.n_points);
    assert_int_equal(x.n_modes, y.n_modes);
    assert_int_equal(x.n_train, y.n_train);
    D = 3 * x.n_points;
    for (i = 0; i < D; i++) { nm += x.mean[i] * x.mean[i]; dm += (x.mean[i] - y.mean[i]) * (x.mean[i] - y.mean[i]); }
    assert_true(sqrt(dm) <= rel * sqrt(nm));
    assert_near(x.total_variance, y.total_variance, rel * x.total_variance);
    for (j = 0; j < x.n_modes; j++) {
        double d = 0;
        assert_near(x.variances[j], y.variances[j], rel * x.variances[0]);
        for (i = 0; i < D; i++) d += (x.modes[j * D + i] - y.modes[j * D + i]) * (x.modes[j * D + i] - y.modes[j * D + i]);
        assert_true(sqrt(d) <= rel * 10);   /* unit modes; 10x for the eigenvector's 1/gap */
    }
    ssm_model_free(&x); ssm_model_free(&y);
}

#define SHAPES "pop/truth/bean_*.vtk"

static void test_merge_equals_single(void **st)
{
    char *err = NULL, c[2000];
    int i, P;
    (void)st;
    assert_int_equal(ssm("model --reference pop/truth/bean_00.vtk --quiet --out single.ssm " SHAPES, &err), 0);
    free(err);
    for (P = 1; P <= 5; P += 2) {   /* 1, 3 and 5 shards */
        char list[400] = "";
        for (i = 0; i < P; i++) {
            snprintf(c, sizeof c, "gram --reference pop/truth/bean_00.vtk --block %d/%d --quiet --out g%d_%d.shard " SHAPES, i, P, P, i);
            assert_int_equal(ssm(c, &err), 0);
            free(err);
            snprintf(list + strlen(list), sizeof list - strlen(list), " g%d_%d.shard", P, i);
        }
        snprintf(c, sizeof c, "model --merge --quiet --out merged%d.ssm%s", P, list);
        assert_int_equal(ssm(c, &err), 0);
        free(err);
        snprintf(c, sizeof c, "merged%d.ssm", P);
        models_close("single.ssm", c, 1e-9);
    }
    /* --modes, and shapes given through --list */
    assert_int_equal(sh("{ ls pop/truth/bean_*.vtk > list.txt; }", NULL), 0);
    assert_int_equal(ssm("gram --reference pop/truth/bean_00.vtk --list list.txt --quiet --out l.shard", &err), 0);
    free(err);
    assert_int_equal(ssm("model --merge --modes 3 --quiet --out m3.ssm l.shard", &err), 0);
    free(err);
    assert_int_equal(ssm("model --reference pop/truth/bean_00.vtk --modes 3 --quiet --out s3.ssm " SHAPES, &err), 0);
    free(err);
    models_close("s3.ssm", "m3.ssm", 1e-9);
    /* the partial eigen-solve (only the kept modes; auto picks it at K >= 8x its block) gives the
       same model: --modes, and --variance (the modes doubled until the fraction is reached) */
    assert_int_equal(ssm("model --merge --modes 3 --eigen partial --quiet --out p3.ssm l.shard", &err), 0);
    free(err);
    models_close("s3.ssm", "p3.ssm", 1e-9);
    /* the solver's random start is seeded: the same shards, the same bytes */
    assert_int_equal(ssm("model --merge --modes 3 --eigen partial --quiet --out p3b.ssm l.shard", &err), 0);
    free(err);
    assert_true(same_bytes("p3.ssm", "p3b.ssm"));
    assert_int_equal(ssm("model --merge --variance 0.995 --eigen partial --quiet --out pv.ssm l.shard", &err), 0);
    free(err);
    assert_int_equal(ssm("model --reference pop/truth/bean_00.vtk --variance 0.995 --quiet --out sv.ssm " SHAPES, &err), 0);
    free(err);
    models_close("sv.ssm", "pv.ssm", 1e-9);
    assert_int_equal(ssm("model --merge --eigen fast --quiet --out z.ssm l.shard", &err), 2);
    free(err);
    assert_false(exists("z.ssm"));
}

/* ---- slice 3: failures ------------------------------------------------------------------------ */

static void refused(const char *args, const char *needle)
{
    char *err = NULL;
    assert_int_equal(ssm(args, &err), 1);
    if (!strstr(err, needle)) fprintf(stderr, "expected '%s' in: %s\n", needle, err);
    assert_non_null(strstr(err, needle));
    free(err);
    assert_false(exists("bad.ssm"));
}

/* the "moved" figure of ssm model --merge-mean's JSON line in g_dir/rel; -1 when absent */
static double moved_in(const char *rel)
{
    char p[2400], *t, *q;
    size_t n = 0;
    double v = -1;
    snprintf(p, sizeof p, "%s/%s", g_dir, rel);
    t = (char *)tu_read_file(p, &n);
    if (t && (q = strstr(t, "\"moved\": "))) v = strtod(q + 9, NULL);
    free(t);
    return v;
}

/* passes of the sharded GPA from reference start (3 mean-pass shards each) until the mean moves
   less than 1e-13; the last mean's name into last; the number of passes */
static int gpa_passes(const char *start, const char *tag, char *last, size_t ln)
{
    char c[2000], *abs = realpath(ssm_bin(), NULL), ref[200];
    int pass, i;
    double prev = 1e300;
    snprintf(ref, sizeof ref, "%s", start);
    for (pass = 1; pass <= 12; pass++) {
        double mv;
        for (i = 0; i < 3; i++) {
            snprintf(c, sizeof c, "gram --mean-pass --reference %s --block %d/3 --quiet --out %s_m%d.shard " SHAPES, ref, i, tag, i);
            assert_int_equal(ssm(c, NULL), 0);
        }
        snprintf(c, sizeof c, "sh -c '%s model --merge-mean --quiet --out %s_r%d.vtk %s_m0.shard %s_m1.shard %s_m2.shard > %s_mv.txt'",
                 abs ? abs : ssm_bin(), tag, pass, tag, tag, tag, tag);
        assert_int_equal(sh(c, NULL), 0);
        snprintf(c, sizeof c, "%s_mv.txt", tag);
        mv = moved_in(c);
        assert_true(mv >= 0);
        if (pass > 2) assert_true(mv < prev || mv < 1e-14);   /* GPA's fixed-point iteration contracts */
        prev = mv;
        snprintf(ref, sizeof ref, "%s_r%d.vtk", tag, pass);
        if (mv < 1e-13) break;
    }
    free(abs);
    snprintf(last, ln, "%s", ref);
    return pass;
}

/* ---- slice 2b: GPA across shards = ssm model's GPA ------------------------------------------ */

static void test_sharded_gpa(void **st)
{
    char *err = NULL, c[2000], ref[200];
    int passes;
    (void)st;
    assert_int_equal(ssm("model --quiet --out gsingle.ssm " SHAPES, &err), 0);   /* one process, GPA */
    free(err);
    /* from the first shape of the list (ssm_gpa's start): the same frame, so the same model */
    passes = gpa_passes("pop/truth/bean_00.vtk", "a", ref, sizeof ref);
    assert_true(passes <= 10);
    snprintf(c, sizeof c, "gram --reference %s --block 0/2 --quiet --out a_g0.shard " SHAPES, ref);
    assert_int_equal(ssm(c, &err), 0);
    free(err);
    snprintf(c, sizeof c, "gram --reference %s --block 1/2 --quiet --out a_g1.shard " SHAPES, ref);
    assert_int_equal(ssm(c, &err), 0);
    free(err);
    assert_int_equal(ssm("model --merge --quiet --out gsh.ssm a_g0.shard a_g1.shard", &err), 0);
    free(err);
    models_close("gsingle.ssm", "gsh.ssm", 1e-9);
    /* from another start: the model up to a rotation (GPA's frame is its start's): the variances */
    passes = gpa_passes("pop/truth/bean_07.vtk", "b", ref, sizeof ref);
    assert_true(passes <= 10);
    snprintf(c, sizeof c, "gram --reference %s --quiet --out b_g.shard " SHAPES, ref);
    assert_int_equal(ssm(c, &err), 0);
    free(err);
    assert_int_equal(ssm("model --merge --quiet --out gsh_b.ssm b_g.shard", &err), 0);
    free(err);
    {
        char pa[600], pb[600];
        ssm_model x, y;
        size_t j;
        snprintf(pa, sizeof pa, "%s/gsingle.ssm", g_dir);
        snprintf(pb, sizeof pb, "%s/gsh_b.ssm", g_dir);
        memset(&x, 0, sizeof x); memset(&y, 0, sizeof y);
        assert_int_equal(ssm_model_load_file(&x, pa, NULL), SSM_OK);
        assert_int_equal(ssm_model_load_file(&y, pb, NULL), SSM_OK);
        assert_int_equal(x.n_modes, y.n_modes);
        assert_near(x.total_variance, y.total_variance, 1e-9 * x.total_variance);
        for (j = 0; j < x.n_modes; j++) assert_near(x.variances[j], y.variances[j], 1e-9 * x.variances[0]);
        ssm_model_free(&x); ssm_model_free(&y);
    }
    /* refusals, nothing written: mean-pass shards are not a model's; a missing or corrupt block */
    refused("model --merge --quiet --out bad.ssm a_m0.shard a_m1.shard a_m2.shard", "shard a_m0.shard: is a mean-pass shard");
    refused("model --merge-mean --quiet --out bad.ssm a_m0.shard a_m2.shard", "block 1/3 is missing");
    assert_int_equal(sh("cp a_m1.shard c_m1.shard && printf 'X' | dd of=c_m1.shard bs=1 seek=300 conv=notrunc 2>/dev/null", NULL), 0);
    refused("model --merge-mean --quiet --out bad.ssm a_m0.shard c_m1.shard a_m2.shard", "shard c_m1.shard: checksum mismatch");
    assert_int_equal(ssm("model --merge-mean --modes 3 --quiet --out bad.vtk a_m0.shard a_m1.shard a_m2.shard", &err), 2);
    free(err);
    assert_false(exists("bad.vtk"));
    /* a Gram shard holds the sums too: it serves as a mean-pass shard */
    assert_int_equal(ssm("model --merge-mean --quiet --out from_gram.vtk a_g0.shard a_g1.shard", &err), 0);
    free(err);
    assert_true(exists("from_gram.vtk"));
}

static void test_shard_failures(void **st)
{
    char *err = NULL, c[2000];
    int i;
    (void)st;
    for (i = 0; i < 4; i++) {
        snprintf(c, sizeof c, "gram --reference pop/truth/bean_00.vtk --block %d/4 --quiet --out f%d.shard " SHAPES, i, i);
        assert_int_equal(ssm(c, &err), 0);
        free(err);
    }
    assert_int_equal(ssm("model --merge --quiet --out good.ssm f0.shard f1.shard f2.shard f3.shard", &err), 0);
    free(err);
    /* missing: the block named, with the command that redoes it */
    refused("model --merge --quiet --out bad.ssm f0.shard f1.shard f3.shard", "block 2/4 is missing");
    refused("model --merge --quiet --out bad.ssm f0.shard f1.shard f3.shard nothere.shard", "nothere.shard");
    /* the same block twice */
    refused("model --merge --quiet --out bad.ssm f0.shard f1.shard f1.shard f3.shard", "are both block 1/4");
    /* corrupt: one byte changed in the middle */
    assert_int_equal(sh("cp f2.shard c2.shard && printf 'X' | dd of=c2.shard bs=1 seek=5000 conv=notrunc 2>/dev/null", NULL), 0);
    refused("model --merge --quiet --out bad.ssm f0.shard f1.shard c2.shard f3.shard", "shard c2.shard: checksum mismatch");
    /* truncated */
    assert_int_equal(sh("head -c 3000 f2.shard > t2.shard", NULL), 0);
    refused("model --merge --quiet --out bad.ssm f0.shard f1.shard t2.shard f3.shard", "shard t2.shard");
    assert_int_equal(sh(": > e2.shard", NULL), 0);
    refused("model --merge --quiet --out bad.ssm f0.shard f1.shard e2.shard f3.shard", "shard e2.shard");
    /* built against another reference */
    assert_int_equal(ssm("gram --reference pop/truth/bean_01.vtk --block 2/4 --quiet --out r2.shard " SHAPES, &err), 0);
    free(err);
    refused("model --merge --quiet --out bad.ssm f0.shard f1.shard r2.shard f3.shard", "shard r2.shard: was built against another reference");
    /* another input list */
    assert_int_equal(ssm("gram --reference pop/truth/bean_00.vtk --block 2/4 --quiet --out o2.shard pop/truth/bean_1*.vtk pop/truth/bean_0*.vtk pop/truth/bean_2*.vtk", &err), 0);
    free(err);
    refused("model --merge --quiet --out bad.ssm f0.shard f1.shard o2.shard f3.shard", "shard o2.shard: belongs to another run");
    /* a shard killed while writing (file-size limit: SIGXFSZ mid-write) leaves no shard, only its
       temporary; the merge then names the missing block */
    {
        char cmd[2000], *abs = realpath(ssm_bin(), NULL);
        int rc;
        snprintf(cmd, sizeof cmd, "sh -c 'ulimit -f 40; exec %s gram --reference pop/truth/bean_00.vtk --block 2/4 --quiet --out k2.shard " SHAPES "'",
                 abs ? abs : ssm_bin());
        free(abs);
        rc = sh(cmd, NULL);
        assert_int_not_equal(rc, 0);
        assert_false(exists("k2.shard"));
        refused("model --merge --quiet --out bad.ssm f0.shard f1.shard f3.shard", "block 2/4 is missing");
        assert_int_equal(sh("rm -f k2.shard.tmp.*", NULL), 0);
        /* rerun alone, merge */
        assert_int_equal(ssm("gram --reference pop/truth/bean_00.vtk --block 2/4 --quiet --out k2.shard " SHAPES, &err), 0);
        free(err);
        assert_int_equal(ssm("model --merge --quiet --out good2.ssm f0.shard f1.shard k2.shard f3.shard", &err), 0);
        free(err);
        assert_true(same_bytes("good.ssm", "good2.ssm"));
    }
    /* a shape changed between the shards and the merge's modes pass */
    assert_int_equal(sh("mkdir -p chg && cp pop/truth/bean_*.vtk chg/", NULL), 0);
    assert_int_equal(ssm("gram --reference chg/bean_00.vtk --quiet --out ch.shard chg/bean_*.vtk", &err), 0);
    free(err);
    assert_int_equal(sh("cp pop/truth/bean_05.vtk chg/bean_04.vtk", NULL), 0);
    refused("model --merge --quiet --out bad.ssm ch.shard", "chg/bean_04.vtk changed since shard ch.shard");
    /* bad arguments */
    assert_int_equal(ssm("gram --reference pop/truth/bean_00.vtk --block 4/4 --quiet --out z.shard " SHAPES, &err), 2);
    free(err);
    assert_int_equal(ssm("gram --quiet --out z.shard " SHAPES, &err), 2);
    free(err);
    assert_int_equal(ssm("model --merge --reference pop/truth/bean_00.vtk --quiet --out z.ssm f0.shard", &err), 2);
    free(err);
    assert_false(exists("z.shard"));
    /* nothing temporary left behind by the failures */
    assert_int_not_equal(sh("ls *.tmp.* 2>/dev/null | grep -q .", NULL), 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_merge_equals_single),
        cmocka_unit_test(test_sharded_gpa),
        cmocka_unit_test(test_shard_failures),
        cmocka_unit_test(test_template_per_subject_bytes),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
