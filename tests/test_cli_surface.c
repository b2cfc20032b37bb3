/* The ssm tool's own surface (issue 16, item 3), checked generically so that a command added
   later is covered without editing this file:
   - every command of `ssm --help` answers `ssm COMMAND --help` and `ssm help COMMAND` with its
     usage and exit 0; `ssm --version` names every header;
   - every flag in a usage text is accepted, and every flag the tool accepts (any "--name"
     string literal of the .c files of examples/ssm that the command takes) is in its usage; a command with
     `--method a|b|...` whose usage differs per method is checked per method (correspond);
   - README's command reference names, per command, exactly the flags of its usage texts.
   "Accepted" is probed without running anything: `ssm COMMAND FLAG [VALUE] --zz-probe` must
   get as far as complaining about --zz-probe (every parser reads all options before acting). */
#define _POSIX_C_SOURCE 200809L
#include "test_util.h"
#include <dirent.h>
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

static const char *ssm_bin(void) { const char *s = getenv("SSM"); return s && *s ? s : "build/ssm"; }

/* Runs ssm with args (NULL-terminated), stdout and stderr together into *out (malloc'd);
   returns the exit status (128 + signal when killed). */
static int run_ssm(char *const *args, char **out)
{
    int fd[2], st = 0;
    pid_t pid;
    size_t n = 0, cap = 4096;
    char *buf = (char *)malloc(cap);
    char *av[64];
    int i;
    assert_non_null(buf);
    av[0] = (char *)ssm_bin();
    for (i = 0; args[i] && i < 62; i++) av[i + 1] = args[i];
    av[i + 1] = NULL;
    assert_int_equal(pipe(fd), 0);
    pid = fork();
    assert_true(pid >= 0);
    if (pid == 0) {
        int nul = open("/dev/null", O_RDONLY);
        if (nul >= 0) dup2(nul, 0);
        dup2(fd[1], 1); dup2(fd[1], 2);
        close(fd[0]); close(fd[1]);
        execv(av[0], av);
        _exit(127);
    }
    close(fd[1]);
    for (;;) {
        ssize_t r;
        if (n + 1024 > cap) { char *b2 = (char *)realloc(buf, cap *= 2); assert_non_null(b2); buf = b2; }
        r = read(fd[0], buf + n, cap - n - 1);
        if (r <= 0) break;
        n += (size_t)r;
    }
    close(fd[0]);
    buf[n] = 0;
    waitpid(pid, &st, 0);
    *out = buf;
    return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + (WIFSIGNALED(st) ? WTERMSIG(st) : 0);
}

/* A set of short strings (flags, names). */
typedef struct strset { char **s; size_t n, cap; } strset;
static int set_has(const strset *t, const char *s)
{
    size_t i;
    for (i = 0; i < t->n; i++) if (!strcmp(t->s[i], s)) return 1;
    return 0;
}
static void set_add(strset *t, const char *s)
{
    if (set_has(t, s)) return;
    if (t->n == t->cap) { t->cap = t->cap ? 2 * t->cap : 32; t->s = (char **)realloc(t->s, t->cap * sizeof *t->s); assert_non_null(t->s); }
    t->s[t->n] = strdup(s);
    assert_non_null(t->s[t->n]);
    t->n++;
}
static void set_free(strset *t)
{
    size_t i;
    for (i = 0; i < t->n; i++) free(t->s[i]);
    free(t->s);
    memset(t, 0, sizeof *t);
}

static int flag_char(char c) { return (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '-'; }

/* The flags ("--name") of a usage text, outside "..." and `...` (examples of other commands'
   options); --help and --quiet (every command's) left out. choice (optional, parallel to the
   set): the first alternative of a "--flag a|b" value, or "". */
static void usage_flags(const char *u, strset *flags, strset *choice)
{
    const char *p;
    int inq = 0, inb = 0;
    for (p = u; *p; p++) {
        if (*p == '"') { inq = !inq; continue; }
        if (*p == '`') { inb = !inb; continue; }
        if (*p == '\n') inq = inb = 0;   /* a quote never spans lines */
        if (inq || inb || p[0] != '-' || p[1] != '-' || !flag_char(p[2]) || p[2] == '-') continue;
        if (p > u && (flag_char(p[-1]) || ((p[-1] >= 'A' && p[-1] <= 'Z')))) continue;
        {
            char f[64], c[64] = "";
            size_t k = 0;
            const char *q = p;
            while (flag_char(*q) && k + 1 < sizeof f) f[k++] = *q++;
            f[k] = 0;
            while (k > 2 && f[k - 1] == '-') f[--k] = 0;
            if (*q == ' ' || *q == '=') {   /* "--tri fan|dual": its first alternative */
                const char *r = q + 1, *bar;
                size_t m = 0;
                while (r[m] && r[m] != ' ' && r[m] != ']' && r[m] != '\n' && r[m] != ')' && r[m] != ',' && r[m] != ';') m++;
                bar = memchr(r, '|', m);
                if (bar && r[0] != '-' && (size_t)(bar - r) < sizeof c) { memcpy(c, r, (size_t)(bar - r)); c[bar - r] = 0; }
            }
            p = q - 1;
            if (!strcmp(f, "--help") || !strcmp(f, "--quiet")) continue;
            if (!set_has(flags, f)) { set_add(flags, f); if (choice) { size_t i = choice->n; set_add(choice, c); (void)i; } }
        }
    }
}

/* choice sets can hold duplicates' positions wrongly via set_add's dedupe: keep a plain list */
typedef struct flaglist { char f[128][64]; char c[128][64]; size_t n; } flaglist;
static void usage_flaglist(const char *u, flaglist *L)
{
    strset f = {0, 0, 0};
    const char *p;
    size_t i;
    L->n = 0;
    usage_flags(u, &f, NULL);
    for (i = 0; i < f.n && L->n < 128; i++) {
        size_t len = strlen(f.s[i]);
        snprintf(L->f[L->n], 64, "%s", f.s[i]);
        L->c[L->n][0] = 0;
        /* the first "--flag a|b" spelling in the text gives the choice */
        for (p = u; (p = strstr(p, f.s[i])) != NULL; p += len) {
            const char *r = p + len, *bar;
            size_t m = 0;
            if (flag_char(*r) || *r != ' ') continue;
            r++;
            while (r[m] && r[m] != ' ' && r[m] != ']' && r[m] != '\n' && r[m] != ')' && r[m] != ';' &&
                   (r[m] != ',' || (r[0] >= 'A' && r[0] <= 'Z'))) m++;
            bar = memchr(r, '|', m);
            if (bar && r[0] != '-' && r[0] != '[' && bar - r < 63) { memcpy(L->c[L->n], r, (size_t)(bar - r)); L->c[L->n][bar - r] = 0; break; }
            if (!bar && m < 40 && r[0] >= 'A' && r[0] <= 'Z' && memchr(r, ',', m)) {   /* "DX,DY,DZ": "1,1,1" */
                size_t q, c = 0;
                for (q = 0; q < m; q++) if (r[q] == ',') { L->c[L->n][c++] = '1'; L->c[L->n][c++] = ','; }
                L->c[L->n][c++] = '1'; L->c[L->n][c] = 0;
                break;
            }
        }
        L->n++;
    }
    set_free(&f);
}

/* The flags of list (n, each "--flag" or "--flag=VALUE") that `ssm <prefix>` accepts, by the
   tool's own probe (ssm --probe-flags, main.c: the parser must get past the flag to the
   argument after it, so nothing runs). */
static void accepted_set(char *const *prefix, char **list, size_t n, strset *acc)
{
    char *av[64], *out, *p;
    size_t k = 0, i, off;
    for (off = 0; off < n; off += 40) {
        size_t m = n - off > 40 ? 40 : n - off;
        k = 0;
        av[k++] = (char *)"--probe-flags";
        for (i = 0; prefix[i]; i++) av[k++] = prefix[i];
        av[k++] = (char *)"--";
        for (i = 0; i < m; i++) av[k++] = list[off + i];
        av[k] = NULL;
        assert_int_equal(run_ssm(av, &out), 0);
        for (p = out; *p;) {
            char *e = strchr(p, '\n');
            if (!e) break;
            *e = 0;
            if (!strncmp(p, "--", 2)) set_add(acc, p);
            p = e + 1;
        }
        free(out);
    }
}

/* Commands of `ssm --help` (lines "  ssm NAME ..."), and each one's help line. */
static void commands(strset *names, strset *lines)
{
    char *args[] = {(char *)"--help", NULL}, *out, *p;
    assert_int_equal(run_ssm(args, &out), 0);
    for (p = out; (p = strstr(p, "\n  ssm ")) != NULL;) {
        char name[64], line[2048];
        size_t k = 0, m = 0;
        p += 7;
        while (flag_char(p[k]) && k + 1 < sizeof name) { name[k] = p[k]; k++; }
        name[k] = 0;
        while (p[m] && p[m] != '\n' && m + 1 < sizeof line) { line[m] = p[m]; m++; }
        line[m] = 0;
        if (k && strcmp(name, "help")) { set_add(names, name); set_add(lines, line); }
    }
    free(out);
}

/* A usage variant: the arguments before the probe ("correspond --method demons") and its text. */
typedef struct variant { char *prefix[4]; char *usage; char label[128]; } variant;

/* "--method a|b|c" alternatives in a text */
static void methods_in(const char *u, strset *m)
{
    const char *p;
    for (p = u; (p = strstr(p, "--method ")) != NULL;) {
        const char *r = p + 9;
        char w[64];
        size_t k;
        p = r;
        if (!strchr("abcdefghijklmnopqrstuvwxyz", *r)) continue;
        for (;;) {
            k = 0;
            while (flag_char(r[k]) && k + 1 < sizeof w) { w[k] = r[k]; k++; }
            w[k] = 0;
            if (k && strcmp(w, "all")) set_add(m, w);
            if (r[k] != '|') break;
            r += k + 1;
        }
    }
}

static size_t variants(variant *v, size_t max)
{
    strset names = {0, 0, 0}, lines = {0, 0, 0};
    size_t i, j, n = 0;
    commands(&names, &lines);
    assert_true(names.n >= 10);
    for (i = 0; i < names.n && n < max; i++) {
        char *args[4], *out;
        strset m = {0, 0, 0};
        size_t base;
        args[0] = names.s[i]; args[1] = (char *)"--help"; args[2] = NULL;
        if (run_ssm(args, &out) != 0) { print_error("ssm %s --help: exit non-zero\n%s\n", names.s[i], out); fail(); }
        assert_true(strlen(out) > 20);
        assert_null(strstr(out, "unknown"));
        memset(&v[n], 0, sizeof v[n]);
        v[n].prefix[0] = names.s[i]; v[n].usage = out;
        snprintf(v[n].label, sizeof v[n].label, "%s", names.s[i]);
        base = n++;
        methods_in(out, &m);
        methods_in(lines.s[i], &m);
        for (j = 0; j < m.n && n < max; j++) {
            char *o2;
            size_t q, dup = 0;
            args[0] = names.s[i]; args[1] = (char *)"--method"; args[2] = m.s[j]; args[3] = (char *)"--help";
            {
                char *a5[5];
                a5[0] = args[0]; a5[1] = args[1]; a5[2] = args[2]; a5[3] = args[3]; a5[4] = NULL;
                assert_int_equal(run_ssm(a5, &o2), 0);
            }
            for (q = base; q < n; q++) if (!strcmp(v[q].usage, o2)) dup = 1;
            if (dup) { free(o2); continue; }
            memset(&v[n], 0, sizeof v[n]);
            v[n].prefix[0] = names.s[i]; v[n].prefix[1] = (char *)"--method"; v[n].prefix[2] = strdup(m.s[j]);
            v[n].usage = o2;
            snprintf(v[n].label, sizeof v[n].label, "%s --method %s", names.s[i], m.s[j]);
            n++;
        }
        set_free(&m);
    }
    /* names' strings stay referenced by the variants: freed with them */
    free(names.s);
    set_free(&lines);
    return n;
}

static void variants_free(variant *v, size_t n)
{
    size_t i, j;
    for (i = 0; i < n; i++) {
        free(v[i].usage);
        free(v[i].prefix[2]);
        for (j = 0; j < i; j++) if (v[j].prefix[0] == v[i].prefix[0]) break;
        if (j == i) free(v[i].prefix[0]);
    }
}

#define MAXV 48

static void test_help_and_version(void **state)
{
    char *a1[] = {(char *)"--version", NULL}, *a2[3], *out, *o2;
    strset names = {0, 0, 0}, lines = {0, 0, 0};
    size_t i;
    const char *hdrs[] = {"ssm_pca.h", "simplex_mesh.h", "vfc.h", "gmm_reg.h", "sph_demons.h", "ccbd.h", "shape_io.h", "synth.h"};
    (void)state;
    assert_int_equal(run_ssm(a1, &out), 0);
    for (i = 0; i < sizeof hdrs / sizeof hdrs[0]; i++) assert_non_null(strstr(out, hdrs[i]));
    assert_true(!strncmp(out, "ssm ", 4));
    free(out);
    commands(&names, &lines);
    for (i = 0; i < names.n; i++) {
        char *a3[] = {(char *)"help", names.s[i], NULL};
        a2[0] = names.s[i]; a2[1] = (char *)"--help"; a2[2] = NULL;
        assert_int_equal(run_ssm(a2, &out), 0);
        assert_int_equal(run_ssm(a3, &o2), 0);
        assert_string_equal(out, o2);                  /* ssm help X = ssm X --help */
        assert_non_null(strstr(out, "usage: ssm "));
        free(out); free(o2);
    }
    /* an unknown command or option is a usage error */
    {
        char *a4[] = {(char *)"no-such-command", NULL}, *a5[] = {(char *)"eval", (char *)"--no-such-flag", NULL};
        assert_int_equal(run_ssm(a4, &out), 2); free(out);
        assert_int_equal(run_ssm(a5, &out), 2); free(out);
    }
    set_free(&names); set_free(&lines);
}

static void test_usage_flags_accepted(void **state)
{
    variant v[MAXV];
    size_t n = variants(v, MAXV), i, j, bad = 0, checked = 0;
    (void)state;
    for (i = 0; i < n; i++) {
        flaglist L;
        char *list[128], buf[128][140];
        size_t m = 0;
        strset acc = {0, 0, 0};
        usage_flaglist(v[i].usage, &L);
        for (j = 0; j < L.n; j++) {
            if (v[i].prefix[1] && !strcmp(L.f[j], "--method")) continue;   /* given by the variant */
            if (L.c[j][0]) snprintf(buf[m], sizeof buf[m], "%s=%s", L.f[j], L.c[j]); else snprintf(buf[m], sizeof buf[m], "%s", L.f[j]);
            list[m] = buf[m]; m++;
        }
        accepted_set(v[i].prefix, list, m, &acc);
        for (j = 0; j < L.n; j++) {
            if (v[i].prefix[1] && !strcmp(L.f[j], "--method")) continue;
            checked++;
            if (!set_has(&acc, L.f[j])) { print_error("ssm %s: usage lists %s, the command refuses it\n", v[i].label, L.f[j]); bad++; }
        }
        set_free(&acc);
    }
    print_message("  %lu usage variants, %lu flags probed\n", (unsigned long)n, (unsigned long)checked);
    variants_free(v, n);
    assert_true(checked > 50);
    assert_int_equal(bad, 0);
}

/* Every "--name" string literal of the tool's sources. */
static size_t source_flags(strset *s)
{
    DIR *d = opendir("examples/ssm");
    struct dirent *e;
    if (!d) return 0;
    while ((e = readdir(d)) != NULL) {
        char path[600], *txt, *p;
        size_t len = strlen(e->d_name), n;
        if (len < 3 || strcmp(e->d_name + len - 2, ".c")) continue;
        snprintf(path, sizeof path, "examples/ssm/%s", e->d_name);
        txt = (char *)tu_read_file(path, &n);
        if (!txt) continue;
        for (p = txt; (p = strstr(p, "\"--")) != NULL; p++) {
            char f[64];
            size_t k = 0;
            const char *q = p + 1;
            while (flag_char(*q) && k + 1 < sizeof f) f[k++] = *q++;
            f[k] = 0;
            /* --version, --probe-flags: main.c's own, before any command; --zz-probe: the probe */
            if (*q == '"' && k > 2 && strcmp(f, "--help") && strcmp(f, "--quiet") && strcmp(f, "--version") &&
                strcmp(f, "--probe-flags") && strcmp(f, "--zz-probe"))
                set_add(s, f);
        }
        free(txt);
    }
    closedir(d);
    return s->n;
}

static void test_accepted_flags_in_usage(void **state)
{
    variant v[MAXV];
    strset src = {0, 0, 0};
    size_t n, i, j, bad = 0, found = 0;
    (void)state;
    if (source_flags(&src) == 0) { print_message("  examples/ssm not found from the working directory: skipped\n"); skip(); }
    n = variants(v, MAXV);
    for (i = 0; i < n; i++) {
        strset uf = {0, 0, 0}, acc = {0, 0, 0};
        char *list[256];
        size_t m = 0;
        usage_flags(v[i].usage, &uf, NULL);
        for (j = 0; j < src.n && m < 256; j++)
            if (!set_has(&uf, src.s[j]) && !(v[i].prefix[1] && !strcmp(src.s[j], "--method"))) list[m++] = src.s[j];
        accepted_set(v[i].prefix, list, m, &acc);
        for (j = 0; j < acc.n; j++) { print_error("ssm %s accepts %s, its usage does not list it\n", v[i].label, acc.s[j]); bad++; }
        set_free(&acc);
        found += uf.n;
        set_free(&uf);
    }
    print_message("  %lu source flags x %lu variants\n", (unsigned long)src.n, (unsigned long)n);
    variants_free(v, n);
    set_free(&src);
    assert_true(found > 0);
    assert_int_equal(bad, 0);
}

/* README's command reference: the ``` block after "## The `ssm` tool"; a line "ssm NAME ..."
   starts NAME's entry, its flags run to the next such line. Per command, its flags must be
   those of its usage texts (every variant). */
static void test_readme_matches_usage(void **state)
{
    size_t n, i, j, bad = 0, len;
    char *readme = (char *)tu_read_file("README.md", &len), *blk, *end, *p;
    variant v[MAXV];
    strset names = {0, 0, 0}, lines = {0, 0, 0};
    (void)state;
    if (!readme) { print_message("  README.md not found from the working directory: skipped\n"); skip(); }
    blk = strstr(readme, "## The `ssm` tool");
    assert_non_null(blk);
    blk = strstr(blk, "\n```\n");
    assert_non_null(blk);
    blk += 5;
    end = strstr(blk, "\n```");
    assert_non_null(end);
    *end = 0;
    commands(&names, &lines);
    n = variants(v, MAXV);
    for (i = 0; i < names.n; i++) {
        strset rf = {0, 0, 0}, uf = {0, 0, 0};
        char key[80];
        int entries = 0;
        snprintf(key, sizeof key, "ssm %s ", names.s[i]);
        for (p = blk; p && *p; p = strchr(p, '\n') ? strchr(p, '\n') + 1 : NULL) {
            if (!strncmp(p, key, strlen(key)) || (!strncmp(p, key, strlen(key) - 1) && p[strlen(key) - 1] == '\n')) {
                char *q = strchr(p, '\n'), *stop;
                /* to the next "ssm " entry line */
                for (stop = q; stop && *stop; stop = strchr(stop + 1, '\n')) if (!strncmp(stop + 1, "ssm ", 4)) break;
                if (stop) { char c = *stop; *stop = 0; usage_flags(p, &rf, NULL); *stop = c; }
                else usage_flags(p, &rf, NULL);
                entries++;
            }
        }
        if (!entries) { print_error("README.md: no entry for ssm %s\n", names.s[i]); bad++; }
        for (j = 0; j < n; j++) if (!strcmp(v[j].prefix[0], names.s[i])) usage_flags(v[j].usage, &uf, NULL);
        for (j = 0; entries && j < uf.n; j++)
            if (!set_has(&rf, uf.s[j])) { print_error("README.md: ssm %s: %s is in the usage, not in README\n", names.s[i], uf.s[j]); bad++; }
        for (j = 0; entries && j < rf.n; j++)
            if (!set_has(&uf, rf.s[j])) { print_error("README.md: ssm %s: %s is in README, not in the usage\n", names.s[i], rf.s[j]); bad++; }
        set_free(&rf); set_free(&uf);
    }
    variants_free(v, n);
    set_free(&names); set_free(&lines);
    free(readme);
    assert_int_equal(bad, 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_help_and_version),
        cmocka_unit_test(test_usage_flags_accepted),
        cmocka_unit_test(test_accepted_flags_in_usage),
        cmocka_unit_test(test_readme_matches_usage),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
