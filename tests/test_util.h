/* Shared cmocka helpers for shapekit tests (tests only, never the headers). */
#ifndef SHAPEKIT_TEST_UTIL_H
#define SHAPEKIT_TEST_UTIL_H
#if !defined(_POSIX_C_SOURCE) && !defined(_WIN32)
#define _POSIX_C_SOURCE 200809L   /* getpid, for tu_tmp_path */
#endif
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#if defined(__GNUC__) || defined(__clang__)
#define TU_UNUSED __attribute__((unused))
#else
#define TU_UNUSED
#endif

/* Debian's cmocka 1.1.5 has no assert_double_equal. */
#define assert_near(a, b, tol) tu_assert_near((double)(a), (double)(b), (double)(tol), #a, #b, __FILE__, __LINE__)
TU_UNUSED static void tu_assert_near(double a, double b, double tol, const char *sa, const char *sb,
                           const char *file, int line)
{
    if (!(fabs(a - b) <= tol)) {
        print_error("%s = %.17g, %s = %.17g, |diff| = %.3g > %.3g\n", sa, a, sb, b, fabs(a - b), tol);
        _fail(file, line);
    }
}

/* The one fail-at-k allocation shim of every test. Route a header's allocator here before its
   implementation:
       #define X_MALLOC(n, u) ((void)(u), tu_malloc(n))
       #define X_FREE(p, u)   ((void)(u), test_free(p))
   (cmocka's test_malloc/test_free, so each test checks its own leaks.)
   tu_fail_after(k): allocation number k (0-based, counted from this call) returns NULL (k < 0:
   none does); tu_fail_off(): none fails from now on, the count kept. tu_alloc_count:
   allocations attempted since the last tu_fail_after, the failed one included, so
   "k >= tu_alloc_count" after a call means nothing failed. */
TU_UNUSED static long tu_fail_at = -1;
TU_UNUSED static long tu_alloc_count = 0;
TU_UNUSED static void *tu_malloc_at(size_t n, const char *file, int line)
{
    long k = tu_alloc_count++;
    if (tu_fail_at >= 0 && k == tu_fail_at) return NULL;
    return _test_malloc(n, file, line);
}
#define tu_malloc(n) tu_malloc_at((n), __FILE__, __LINE__)
TU_UNUSED static void tu_fail_after(long k) { tu_fail_at = k; tu_alloc_count = 0; }
TU_UNUSED static void tu_fail_off(void) { tu_fail_at = -1; }

/* The project's one table of result codes (docs/conventions.md): every entry's number, and its
   string starting with the table's sentence, all strings distinct; str(r) wraps the header's
   x_result_string, unknown is its answer for a number outside the header's enum. */
typedef struct tu_code { int got, want; const char *lead; } tu_code;
TU_UNUSED static void tu_check_codes(const tu_code *t, size_t n, const char *(*str)(int), const char *unknown)
{
    size_t i, j;
    for (i = 0; i < n; i++) {
        const char *si = str(t[i].got);
        assert_int_equal(t[i].got, t[i].want);
        assert_non_null(si);
        assert_int_equal(strncmp(si, t[i].lead, strlen(t[i].lead)), 0);
        for (j = 0; j < i; j++) assert_string_not_equal(si, str(t[j].got));
    }
    assert_string_equal(str(-99), unknown);
}

/* 1 under `make valgrind` (SHAPEKIT_VALGRIND=1, mk/robust.mk): the slowest tests shrink their
   largest cases (fewer real masks, a coarser sampling) and say so, instead of being left out. */
TU_UNUSED static int tu_valgrind(void) { const char *s = getenv("SHAPEKIT_VALGRIND"); return s && *s && strcmp(s, "0"); }
/* 1 in make test's sanitized jobs (SHAPEKIT_SANITIZED=1, the asan/ builds). */
TU_UNUSED static int tu_sanitized(void) { const char *s = getenv("SHAPEKIT_SANITIZED"); return s && *s && strcmp(s, "0"); }
#if defined(_POSIX_C_SOURCE) && _POSIX_C_SOURCE >= 200112L
/* The tests that drive the tool's whole correspondence pipeline (test_correspondence, test_cli)
   run its placement on smaller subsets under valgrind and the sanitizers: SSM_PLACE_POINTS /
   SSM_PLACE_SCREEN 500 / 200 instead of 1500 / 600 and the curvature-guided turn within +-8
   degrees instead of +-25 (SSM_TURN_RANGE), place.c's measurement hooks. Placement is most of
   each subject's time (gadsm on a bone: 4.9 of 6.8 s), and under memcheck the registration
   stage alone took 90-200 s per subject at the defaults. Every stage still runs, on the same
   populations, with the same assertions (held under memcheck at these sizes: docs/robustness.md).
   Returns 1 when it set them. */
TU_UNUSED static int tu_small_placement(void)
{
    if (!tu_valgrind() && !tu_sanitized()) return 0;
    setenv("SSM_PLACE_POINTS", "500", 1);
    setenv("SSM_PLACE_SCREEN", "200", 1);
    setenv("SSM_TURN_RANGE", "8", 1);
    return 1;
}
#endif

/* Real data lives in ../shared/data (or $SHAPEKIT_DATA). Returns a malloc'd path, or NULL when
   the file is absent, in which case the caller calls skip(). */
TU_UNUSED static char *tu_data_path(const char *rel)
{
    const char *root = getenv("SHAPEKIT_DATA");
    char *p; FILE *f; size_t n;
    if (!root || !*root) root = "../shared/data";
    n = strlen(root) + strlen(rel) + 2;
    p = (char *)malloc(n);
    if (!p) return NULL;
    snprintf(p, n, "%s/%s", root, rel);
    f = fopen(p, "rb");
    if (!f) { free(p); return NULL; }
    fclose(f);
    return p;
}

/* A scratch file name unique to this process: "/tmp/shapekit_<pid>/<name>" (the directory made on
   first use, removed at exit when empty). make test runs the plain, float and sanitized builds of
   a test at the same time, so a fixed name would be written by several of them at once; files
   that name each other by base name (.mhd + .raw) stay side by side. Eight names can be live at
   a time (a ring of buffers). */
#include <unistd.h>
#include <sys/stat.h>
TU_UNUSED static char tu__tmp_dir[128];
TU_UNUSED static void tu__tmp_rmdir(void) { if (tu__tmp_dir[0]) rmdir(tu__tmp_dir); }
TU_UNUSED static const char *tu_tmp_path(const char *name)
{
    static char ring[8][256];
    static unsigned next;
    char *b = ring[next++ % 8];
    if (!tu__tmp_dir[0]) {
        snprintf(tu__tmp_dir, sizeof tu__tmp_dir, "/tmp/shapekit_%ld", (long)getpid());
        if (mkdir(tu__tmp_dir, 0700) == 0) atexit(tu__tmp_rmdir);
    }
    snprintf(b, sizeof ring[0], "%s/%s", tu__tmp_dir, name);
    return b;
}

/* Read a whole file into memory (tests only). */
TU_UNUSED static unsigned char *tu_read_file(const char *path, size_t *size)
{
    FILE *f = fopen(path, "rb"); unsigned char *buf; long n;
    if (!f) return NULL;
    if (fseek(f, 0, SEEK_END) != 0 || (n = ftell(f)) < 0 || fseek(f, 0, SEEK_SET) != 0) { fclose(f); return NULL; }
    buf = (unsigned char *)malloc((size_t)n + 1);
    if (buf && fread(buf, 1, (size_t)n, f) != (size_t)n) { free(buf); buf = NULL; }
    fclose(f);
    if (buf) { buf[n] = 0; *size = (size_t)n; }
    return buf;
}

/* Deterministic test RNG (splitmix64). */
TU_UNUSED static uint64_t tu_rng_next(uint64_t *s)
{
    uint64_t z = (*s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}
TU_UNUSED static double tu_rng_uniform(uint64_t *s) { return (double)(tu_rng_next(s) >> 11) * (1.0 / 9007199254740992.0); }
TU_UNUSED static double tu_rng_normal(uint64_t *s)
{
    double u = tu_rng_uniform(s), v = tu_rng_uniform(s);
    if (u < 1e-300) u = 1e-300;
    return sqrt(-2.0 * log(u)) * cos(6.283185307179586 * v);
}
/* Kept for tests that reference it to silence unused-function warnings. */
TU_UNUSED static void tu_unused_(void) {}

/* The ssm tool the tests run: $SSM, else build/ssm. */
TU_UNUSED static const char *tu_ssm_bin(void) { const char *s = getenv("SSM"); return s && *s ? s : "build/ssm"; }

#ifndef _WIN32
#include <sys/wait.h>
/* Run `$SSM args` through the shell with stdout into the file of, stderr into ef, then read them
   into *out / *err (malloc'd, "" when empty; either may be NULL). Returns the tool's exit
   status, 128 when it was killed, -1 when no shell ran. */
TU_UNUSED static int tu_run_ssm(const char *args, const char *of, const char *ef, char **out, char **err)
{
    char cmd[8192];
    size_t n;
    int st;
    snprintf(cmd, sizeof cmd, "%s %s >%s 2>%s", tu_ssm_bin(), args, of, ef);
    st = system(cmd);
    if (out) { *out = (char *)tu_read_file(of, &n); if (!*out) *out = strdup(""); }
    if (err) { *err = (char *)tu_read_file(ef, &n); if (!*err) *err = strdup(""); }
    if (st == -1) return -1;
    return WIFEXITED(st) ? WEXITSTATUS(st) : 128;
}
#endif

/* The numbers of the JSON array "key": [...] (its first occurrence; null reads as NaN) into v
   (at most cap kept); returns how many the array has, 0 when it is absent or malformed. */
TU_UNUSED static size_t tu_json_array(const char *js, const char *key, double *v, size_t cap)
{
    char pat[128];
    const char *p;
    size_t n = 0;
    snprintf(pat, sizeof pat, "\"%s\":", key);
    p = strstr(js, pat);
    if (!p) return 0;
    p = strchr(p, '[');
    if (!p) return 0;
    p++;
    while (*p && *p != ']') {
        char *e;
        double x;
        while (*p == ' ' || *p == ',' || *p == '\n') p++;
        if (*p == ']') break;
        if (!strncmp(p, "null", 4)) { x = NAN; e = (char *)p + 4; }
        else x = strtod(p, &e);
        if (e == p) return 0;
        if (n < cap) v[n] = x;
        n++;
        p = e;
    }
    return n;
}

#endif
