/* Unit tests of the ssm tool's own helpers (examples/ssm/cli.c), compiled in directly:
   cli_grid_subsample (now gmm_reg.h's gmmreg_grid_subsample underneath). */
#define _POSIX_C_SOURCE 200809L
#define _XOPEN_SOURCE 700   /* cli.c's realpath */
#include "test_util.h"
#define SHAPE_IO_IMPLEMENTATION
#include "shape_io.h"
#define GMM_REG_IMPLEMENTATION
#include "gmm_reg.h"
#include "ssm/cli.c"

/* n points on a sphere of radius 20 (Fibonacci lattice, deterministic). */
static double *sphere_points(size_t n)
{
    double *p = (double *)malloc(sizeof(double) * 3 * n), ga = 3.14159265358979323846 * (3.0 - sqrt(5.0));
    size_t i;
    assert_non_null(p);
    for (i = 0; i < n; i++) {
        double z = 1.0 - 2.0 * ((double)i + 0.5) / (double)n, r = sqrt(1.0 - z * z), a = ga * (double)i;
        p[3 * i] = 20.0 * r * cos(a); p[3 * i + 1] = 20.0 * r * sin(a); p[3 * i + 2] = 20.0 * z;
    }
    return p;
}

static void test_grid_subsample_count_and_order(void **state)
{
    size_t n = 20000, target, *idx = (size_t *)malloc(sizeof(size_t) * n), *idx2 = (size_t *)malloc(sizeof(size_t) * n), m, k;
    double *p = sphere_points(n);
    (void)state;
    assert_non_null(idx); assert_non_null(idx2);
    for (target = 200; target <= 5000; target *= 5) {
        m = cli_grid_subsample(p, n, target, idx);
        print_message("  target %lu -> %lu points\n", (unsigned long)target, (unsigned long)m);
        assert_true((double)m >= 0.9 * (double)target && (double)m <= 1.1 * (double)target);
        for (k = 1; k < m; k++) assert_true(idx[k] > idx[k - 1]); /* increasing, hence distinct */
        assert_true(idx[m - 1] < n);
        assert_int_equal(cli_grid_subsample(p, n, target, idx2), m); /* deterministic */
        assert_memory_equal(idx, idx2, m * sizeof *idx);
    }
    /* the copied subset holds exactly the indexed points */
    {
        size_t c = 0;
        double *sp = cli_grid_subset_points(p, n, 1000, &c);
        assert_non_null(sp);
        assert_int_equal(c, cli_grid_subsample(p, n, 1000, idx));
        for (k = 0; k < c; k++) assert_memory_equal(sp + 3 * k, p + 3 * idx[k], 3 * sizeof(double));
        free(sp);
        assert_null(cli_grid_subset_points(p, 0, 1000, &c));
        assert_int_equal(c, 0);
    }
    /* n <= target: every index */
    m = cli_grid_subsample(p, 100, 100, idx);
    assert_int_equal(m, 100);
    for (k = 0; k < m; k++) assert_int_equal(idx[k], k);
    free(p); free(idx); free(idx2);
}

/* Stratified: the subset covers the sphere evenly. A cap holding 1/8 of the area must hold
   about 1/8 of the chosen points even when the input is 4x denser there. */
static void test_grid_subsample_uniform(void **state)
{
    size_t n = 20000, nd, m, k, in_cap = 0, j = 0;
    double *p = sphere_points(n), *q;
    size_t *idx;
    (void)state;
    /* cap z > 15 (area fraction (20-15)/40 = 1/8): add 3 more copies of its points, jittered */
    for (k = 0; k < n; k++) if (p[3 * k + 2] > 15.0) j++;
    nd = n + 3 * j;
    q = (double *)malloc(sizeof(double) * 3 * nd);
    idx = (size_t *)malloc(sizeof(size_t) * nd);
    assert_non_null(q); assert_non_null(idx);
    memcpy(q, p, sizeof(double) * 3 * n);
    for (j = n, k = 0; k < n; k++)
        if (p[3 * k + 2] > 15.0) {
            int c;
            for (c = 1; c <= 3; c++, j++) {
                q[3 * j] = p[3 * k] + 0.05 * c; q[3 * j + 1] = p[3 * k + 1] - 0.03 * c; q[3 * j + 2] = p[3 * k + 2];
            }
        }
    m = cli_grid_subsample(q, nd, 1000, idx);
    for (k = 0; k < m; k++) in_cap += q[3 * idx[k] + 2] > 15.0;
    print_message("  cap holds %lu of %lu chosen points (input: %.3f of the points)\n", (unsigned long)in_cap,
                  (unsigned long)m, (double)(nd - n + (nd - n) / 3) / (double)nd);
    assert_true((double)in_cap / (double)m > 0.08 && (double)in_cap / (double)m < 0.18);
    free(p); free(q); free(idx);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_grid_subsample_count_and_order),
        cmocka_unit_test(test_grid_subsample_uniform),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
