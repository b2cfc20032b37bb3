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
#define SHAPE_IO_IMPLEMENTATION
#include "shape_io.h"
#include <dirent.h>
#include <sys/stat.h>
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
            if (!bar && m > 0 && m < 40 && r[0] >= 'a' && r[0] <= 'z') {   /* "--labels all": the literal */
                memcpy(L->c[L->n], r, m); L->c[L->n][m] = 0;
                break;
            }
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
    {   /* the lines of `ssm --help`: each flag accepted by the command (by one of its --method variants) */
        strset names = {0, 0, 0}, lines = {0, 0, 0};
        commands(&names, &lines);
        for (i = 0; i < names.n; i++) {
            flaglist L;
            char *list[128], buf[128][140];
            size_t m = 0, q;
            strset acc = {0, 0, 0};
            usage_flaglist(lines.s[i], &L);
            for (q = 0; q < n; q++) {   /* "--pose ...": the value spelled out in the command's own usage */
                flaglist U;
                size_t u;
                if (strcmp(v[q].prefix[0], names.s[i])) continue;
                usage_flaglist(v[q].usage, &U);
                for (j = 0; j < L.n; j++)
                    for (u = 0; u < U.n && !L.c[j][0]; u++) if (!strcmp(U.f[u], L.f[j])) memcpy(L.c[j], U.c[u], sizeof L.c[j]);
            }
            for (j = 0; j < L.n; j++) {
                if (L.c[j][0]) snprintf(buf[m], sizeof buf[m], "%s=%s", L.f[j], L.c[j]); else snprintf(buf[m], sizeof buf[m], "%s", L.f[j]);
                list[m] = buf[m]; m++;
            }
            for (q = 0; q < n; q++) if (!strcmp(v[q].prefix[0], names.s[i])) accepted_set(v[q].prefix, list, m, &acc);
            for (j = 0; j < L.n; j++)
                if (!set_has(&acc, L.f[j]) && strcmp(L.f[j], "--method")) { print_error("ssm --help: 'ssm %s' lists %s, the command refuses it\n", names.s[i], L.f[j]); bad++; }
            set_free(&acc);
        }
        set_free(&names); set_free(&lines);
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


/* ---- items 1 and 2: inputs protected, stale outputs, no silent geometry -------------------- */

static char g_dir[256];

static const char *tmp(const char *name)
{
    static char buf[8][512];
    static int k = 0;
    k = (k + 1) % 8;
    snprintf(buf[k], sizeof buf[k], "%s/%s", g_dir, name);
    return buf[k];
}

/* ssm args... (NULL-terminated, at most 30): exit status, output in *out (freed by the caller) */
static int ssm(char **out, ...)
{
    va_list ap;
    char *av[32];
    int n = 0;
    va_start(ap, out);
    while (n < 31 && (av[n] = va_arg(ap, char *)) != NULL) n++;
    va_end(ap);
    av[n] = NULL;
    return run_ssm(av, out);
}
#define SSM(out, ...) ssm(out, __VA_ARGS__, (char *)NULL)

/* icosahedron (closed), scaled along x by sx; drop > 0 leaves out that many faces (open) */
static void write_ico(const char *path, double sx, int drop)
{
    static const double v[12][3] = {
        {-1, 1.618034, 0}, {1, 1.618034, 0}, {-1, -1.618034, 0}, {1, -1.618034, 0},
        {0, -1, 1.618034}, {0, 1, 1.618034}, {0, -1, -1.618034}, {0, 1, -1.618034},
        {1.618034, 0, -1}, {1.618034, 0, 1}, {-1.618034, 0, -1}, {-1.618034, 0, 1}};
    static const unsigned t[20][3] = {
        {0, 11, 5}, {0, 5, 1}, {0, 1, 7}, {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4}, {11, 10, 2},
        {10, 7, 6}, {7, 1, 8}, {3, 9, 4}, {3, 4, 2}, {3, 2, 6}, {3, 6, 8}, {3, 8, 9}, {4, 9, 5},
        {2, 4, 11}, {6, 2, 10}, {8, 6, 7}, {9, 8, 1}};
    FILE *f = fopen(path, "w");
    int i;
    assert_non_null(f);
    fprintf(f, "OFF\n12 %d 0\n", 20 - drop);
    for (i = 0; i < 12; i++) fprintf(f, "%.17g %.17g %.17g\n", 10 * sx * v[i][0], 10 * v[i][1], 10 * (1 + 0.03 * sx) * v[i][2]);
    for (i = drop; i < 20; i++) fprintf(f, "3 %u %u %u\n", t[i][0], t[i][1], t[i][2]);
    fclose(f);
}

static unsigned char *slurp(const char *path, size_t *n)
{
    unsigned char *d = tu_read_file(path, n);
    return d;
}

static void assert_same_file(const char *path, const unsigned char *want, size_t n)
{
    size_t m;
    unsigned char *d = slurp(path, &m);
    assert_non_null(d);
    assert_int_equal(m, n);
    assert_memory_equal(d, want, n);
    free(d);
}

static int setup_dir(void **state)
{
    (void)state;
    snprintf(g_dir, sizeof g_dir, "/tmp/shapekit_cli_surface_%ld", (long)getpid());
    mkdir(g_dir, 0777);
    return 0;
}

static int teardown_dir(void **state)
{
    char cmd[600];
    (void)state;
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", g_dir);
    return system(cmd) == 0 ? 0 : -1;
}

static void test_inputs_never_modified(void **state)
{
    char *out, d1[600];
    unsigned char *a0;
    size_t na;
    (void)state;
    write_ico(tmp("a.off"), 1.0, 0); write_ico(tmp("b.off"), 1.2, 0); write_ico(tmp("c.off"), 0.9, 0);
    a0 = slurp(tmp("a.off"), &na);
    assert_non_null(a0);
    /* --out is an input (model), a symlink to one (register), a hard link (model) */
    assert_int_equal(SSM(&out, "model", "--out", tmp("a.off"), tmp("a.off"), tmp("b.off")), 2);
    assert_non_null(strstr(out, "refusing to overwrite")); free(out);
    assert_same_file(tmp("a.off"), a0, na);
    assert_int_equal(symlink(tmp("a.off"), tmp("link.off")), 0);
    assert_int_equal(SSM(&out, "register", "--method", "icp", "--out", tmp("link.off"), tmp("a.off"), tmp("b.off")), 2); free(out);
    assert_same_file(tmp("a.off"), a0, na);
    assert_int_equal(link(tmp("b.off"), tmp("hard.off")), 0);
    assert_int_equal(SSM(&out, "model", "--out", tmp("hard.off"), tmp("a.off"), tmp("b.off")), 2); free(out);
    /* an output directory that holds an input (correspond, augment, sample's --model) */
    assert_int_equal(SSM(&out, "correspond", "--method", "naive", "--out", g_dir, tmp("a.off"), tmp("b.off"), tmp("c.off")), 2);
    assert_non_null(strstr(out, "holds the input")); free(out);
    assert_same_file(tmp("a.off"), a0, na);
    snprintf(d1, sizeof d1, "%s/..", tmp("sub"));
    mkdir(tmp("sub"), 0777);
    assert_int_equal(SSM(&out, "augment", "--method", "nrm", "--count", "1", "--out", d1, tmp("a.off"), tmp("b.off"), tmp("c.off")), 2); free(out);
    /* options given twice, or in conflict */
    assert_int_equal(SSM(&out, "model", "--modes", "1", "--modes", "2", "--out", tmp("m.ssm"), tmp("a.off"), tmp("b.off")), 2);
    assert_non_null(strstr(out, "given twice")); free(out);
    assert_int_equal(SSM(&out, "model", "--modes", "1", "--variance", "0.9", "--out", tmp("m.ssm"), tmp("a.off"), tmp("b.off")), 2);
    assert_non_null(strstr(out, "give one")); free(out);
    /* the refused runs wrote nothing */
    {
        struct stat st;
        assert_int_not_equal(stat(tmp("m.ssm"), &st), 0);
        assert_int_not_equal(stat(tmp("qc.json"), &st), 0);
    }
    free(a0);
}

static void test_stale_outputs_and_manifest(void **state)
{
    char *out, in[3][600], odir[600];
    struct stat st;
    (void)state;
    mkdir(tmp("in"), 0777);
    snprintf(in[0], sizeof in[0], "%s", tmp("in/s0.off")); snprintf(in[1], sizeof in[1], "%s", tmp("in/s1.off"));
    snprintf(in[2], sizeof in[2], "%s", tmp("in/s2.off"));
    write_ico(in[0], 1.0, 0); write_ico(in[1], 1.15, 0); write_ico(in[2], 0.9, 0);
    snprintf(odir, sizeof odir, "%s", tmp("corr"));
    assert_int_equal(SSM(&out, "correspond", "--method", "naive", "--quiet", "--out", odir, in[0], in[1], in[2]), 0); free(out);
    assert_int_equal(stat(tmp("corr/s1.vtk"), &st), 0);
    {
        size_t n;
        char *qc = (char *)slurp(tmp("corr/qc.json"), &n);
        assert_non_null(qc);
        assert_non_null(strstr(qc, "\"files\": [\"s0.vtk\", \"s1.vtk\", \"s2.vtk\"]"));
        free(qc);
    }
    /* s1 now fails: no current-looking s1.vtk, the manifest without it, eval DIR takes 2 */
    { FILE *f = fopen(in[1], "w"); assert_non_null(f); fputs("not a mesh\n", f); fclose(f); }
    assert_int_equal(SSM(&out, "correspond", "--method", "naive", "--quiet", "--out", odir, in[0], in[1], in[2]), 1); free(out);
    assert_int_not_equal(stat(tmp("corr/s1.vtk"), &st), 0);
    assert_int_equal(stat(tmp("corr/s1.vtk.stale"), &st), 0);
    assert_int_equal(stat(tmp("corr/s0.vtk"), &st), 0);
    assert_int_not_equal(stat(tmp("corr/s0.vtk.stale"), &st), 0);
    {
        size_t n;
        char *qc = (char *)slurp(tmp("corr/qc.json"), &n);
        assert_non_null(qc);
        assert_non_null(strstr(qc, "\"files\": [\"s0.vtk\", \"s2.vtk\"]"));
        free(qc);
    }
    assert_int_equal(SSM(&out, "eval", "--samples", "10", "--quiet", odir), 0);
    assert_non_null(strstr(out, "# 2 shapes"));
    /* two shapes: G is not computed, printed null as in --json, not nan */
    assert_non_null(strstr(out, "null")); assert_null(strstr(out, "nan"));
    free(out);
    /* a usage error leaves the previous run as it was */
    assert_int_equal(SSM(&out, "correspond", "--method", "naive", "--no-such-option", "--out", odir, in[0], in[2]), 2); free(out);
    assert_int_equal(stat(tmp("corr/s0.vtk"), &st), 0);
    assert_int_equal(stat(tmp("corr/qc.json"), &st), 0);
}

/* a 16^3 NIfTI ball (labels lab inside x < 8, lab2 elsewhere) written by shape_io.h, then its
   header patched: pixdim[axis] = pix, qform/sform codes 0 */
static void write_ball(const char *path, float lab, float lab2, int axis, float pix)
{
    sio_volume v;
    sio_error e;
    size_t x, y, z, n;
    unsigned char *d;
    FILE *f;
    memset(&v, 0, sizeof v);
    v.nx = v.ny = v.nz = 16;
    v.data = (float *)calloc(16 * 16 * 16, sizeof(float));
    assert_non_null(v.data);
    for (z = 0; z < 16; z++) for (y = 0; y < 16; y++) for (x = 0; x < 16; x++)
        if ((x - 8.0) * (x - 8.0) + (y - 8.0) * (y - 8.0) + (z - 8.0) * (z - 8.0) < 25) v.data[(z * 16 + y) * 16 + x] = x < 8 ? lab : lab2;
    v.spacing[0] = v.spacing[1] = v.spacing[2] = 1;
    v.direction[0] = v.direction[4] = v.direction[8] = 1;
    assert_int_equal(sio_write_nifti_file(path, &v, 16, 0, &e), SIO_OK);
    free(v.data);
    if (!axis) return;
    d = slurp(path, &n);
    assert_non_null(d);
    memcpy(d + 76 + 4 * axis, &pix, 4);   /* little-endian host, as the writer */
    d[252] = d[253] = d[254] = d[255] = 0;
    f = fopen(path, "wb"); assert_non_null(f); assert_int_equal(fwrite(d, 1, n, f), n); fclose(f);
    free(d);
}

static void test_no_silent_geometry(void **state)
{
    char *out;
    (void)state;
    /* several labels: named, and --label L / --labels all said out loud */
    write_ball(tmp("two.nii"), 1, 2, 0, 0);
    assert_int_equal(SSM(&out, "surface", "--out", tmp("two.vtk"), tmp("two.nii")), 1);
    assert_non_null(strstr(out, "several labels (1, 2)")); free(out);
    assert_int_equal(SSM(&out, "surface", "--label", "2", "--out", tmp("two.vtk"), tmp("two.nii")), 0); free(out);
    assert_int_equal(SSM(&out, "surface", "--labels", "all", "--out", tmp("two.vtk"), tmp("two.nii")), 0); free(out);
    write_ball(tmp("two2.nii"), 1, 2, 0, 0);
    assert_int_equal(SSM(&out, "correspond", "--method", "nicp", "--out", tmp("c2"), tmp("two.nii"), tmp("two2.nii")), 1);
    assert_non_null(strstr(out, "several labels")); free(out);
    /* NIfTI pixdim zero, negative, NaN without qform/sform: an error naming the field */
    write_ball(tmp("p0.nii"), 1, 1, 2, 0.0f);
    assert_int_equal(SSM(&out, "surface", "--out", tmp("p.vtk"), tmp("p0.nii")), 1);
    assert_non_null(strstr(out, "pixdim[2] = 0")); free(out);
    write_ball(tmp("pn.nii"), 1, 1, 1, -1.0f);
    assert_int_equal(SSM(&out, "surface", "--out", tmp("p.vtk"), tmp("pn.nii")), 1);
    assert_non_null(strstr(out, "pixdim[1] = -1")); free(out);
    write_ball(tmp("pnan.nii"), 1, 1, 3, (float)NAN);
    assert_int_equal(SSM(&out, "surface", "--out", tmp("p.vtk"), tmp("pnan.nii")), 1);
    assert_non_null(strstr(out, "pixdim[3]")); assert_non_null(strstr(out, "not finite"));
    /* the path once */
    { const char *p = strstr(out, "pnan.nii"); assert_non_null(p); assert_null(strstr(p + 1, "pnan.nii")); }
    free(out);
    /* an open subject or template mesh for nicp: refused unless --allow-open */
    write_ico(tmp("o0.off"), 1.0, 0); write_ico(tmp("o1.off"), 1.1, 2); write_ico(tmp("o2.off"), 0.95, 0);
    assert_int_equal(SSM(&out, "correspond", "--method", "nicp", "--quiet", "--out", tmp("co"), tmp("o0.off"), tmp("o1.off"), tmp("o2.off")), 1);
    assert_non_null(strstr(out, "open surface")); free(out);
    assert_int_equal(SSM(&out, "correspond", "--method", "nicp", "--quiet", "--template", tmp("o1.off"), "--out", tmp("co2"), tmp("o0.off"), tmp("o2.off")), 1);
    assert_non_null(strstr(out, "template")); free(out);
    assert_int_equal(SSM(&out, "correspond", "--method", "naive", "--quiet", "--allow-open", "--out", tmp("co3"), tmp("o0.off"), tmp("o1.off"), tmp("o2.off")), 0); free(out);
    /* out-of-range values say why; a directory as --model says so */
    assert_int_equal(SSM(&out, "correspond", "--method", "gadsm", "--beta", "-1", "--out", tmp("cb"), tmp("two.nii")), 2);
    assert_non_null(strstr(out, "--beta")); assert_non_null(strstr(out, "positive")); free(out);
    assert_int_equal(SSM(&out, "project", "--model", g_dir, tmp("o0.off")), 1);
    assert_non_null(strstr(out, "is a directory")); assert_null(strstr(out, "out of memory")); free(out);
    /* identical shapes: the population is named, not one file */
    assert_int_equal(SSM(&out, "eval", "--samples", "10", tmp("o0.off"), tmp("o0.off"), tmp("o0.off")), 1);
    assert_non_null(strstr(out, "the 3 shapes")); assert_null(strstr(out, "o0.off")); free(out);
}

/* ssm groom and ssm augment, like correspond: a rerun marks the earlier run's per-subject outputs
   it does not write again <file>.stale, and its manifest (qc.json, augment.json "files") lists
   only this run's files, which is all ssm eval DIR takes; ssm synth's numbered outputs likewise;
   inputs of one name (one output) are refused by groom and correspond */
static void test_stale_groom_and_augment(void **state)
{
    char *out, in[3][600], gdir[600], adir[600];
    struct stat st;
    int i;
    (void)state;
    mkdir(tmp("gin"), 0777);
    for (i = 0; i < 3; i++) { snprintf(in[i], sizeof in[i], "%s/g%d.nii", tmp("gin"), i); write_ball(in[i], 1, 1, 0, 0); }
    snprintf(gdir, sizeof gdir, "%s", tmp("groomed"));
    assert_int_equal(SSM(&out, "groom", "--genus0", "--quiet", "--out", gdir, in[0], in[1], in[2]), 0); free(out);
    {
        size_t n;
        char *qc = (char *)slurp(tmp("groomed/qc.json"), &n);
        assert_non_null(qc);
        assert_non_null(strstr(qc, "\"files\": [\"g0.nii.gz\", \"g0.vtk\", \"g1.nii.gz\", \"g1.vtk\", \"g2.nii.gz\", \"g2.vtk\"]"));
        free(qc);
    }
    /* eval DIR takes the three meshes (not the volumes): three copies of one ball do not vary */
    assert_int_equal(SSM(&out, "eval", "--samples", "10", gdir), 1);
    assert_non_null(strstr(out, "the 3 shapes")); free(out);
    /* g1 now fails: its outputs become .stale, the manifest and eval DIR leave it out */
    { FILE *f = fopen(in[1], "w"); assert_non_null(f); fputs("not a volume\n", f); fclose(f); }
    assert_int_equal(SSM(&out, "groom", "--genus0", "--quiet", "--out", gdir, in[0], in[1], in[2]), 1);
    assert_non_null(strstr(out, "g1.nii")); free(out);
    assert_int_not_equal(stat(tmp("groomed/g1.nii.gz"), &st), 0);
    assert_int_not_equal(stat(tmp("groomed/g1.vtk"), &st), 0);
    assert_int_equal(stat(tmp("groomed/g1.nii.gz.stale"), &st), 0);
    assert_int_equal(stat(tmp("groomed/g1.vtk.stale"), &st), 0);
    assert_int_equal(stat(tmp("groomed/g0.vtk"), &st), 0);
    assert_int_not_equal(stat(tmp("groomed/g0.vtk.stale"), &st), 0);
    {
        size_t n;
        char *qc = (char *)slurp(tmp("groomed/qc.json"), &n);
        assert_non_null(qc);
        assert_non_null(strstr(qc, "\"files\": [\"g0.nii.gz\", \"g0.vtk\", \"g2.nii.gz\", \"g2.vtk\"]"));
        assert_non_null(strstr(qc, "\"error\""));
        free(qc);
    }
    assert_int_equal(SSM(&out, "eval", "--samples", "10", gdir), 1);
    assert_non_null(strstr(out, "the 2 shapes")); free(out);
    /* g1 readable again: written again, its .stale copies of the first run dropped */
    write_ball(in[1], 1, 1, 0, 0);
    assert_int_equal(SSM(&out, "groom", "--genus0", "--quiet", "--out", gdir, in[0], in[1], in[2]), 0); free(out);
    assert_int_equal(stat(tmp("groomed/g1.vtk"), &st), 0);
    assert_int_not_equal(stat(tmp("groomed/g1.vtk.stale"), &st), 0);
    assert_int_not_equal(stat(tmp("groomed/g1.nii.gz.stale"), &st), 0);
    /* two inputs of one name would write one output: refused before anything is written */
    assert_int_equal(SSM(&out, "groom", "--quiet", "--out", tmp("groomed2"), in[0], in[0]), 2);
    assert_non_null(strstr(out, "distinct names")); free(out);
    assert_int_not_equal(stat(tmp("groomed2/g0.nii.gz"), &st), 0);

    /* augment: 3 instances, then 2: aug_0002 is stale and eval DIR takes 2 */
    write_ico(tmp("gin/a.off"), 1.0, 0); write_ico(tmp("gin/b.off"), 1.15, 0); write_ico(tmp("gin/c.off"), 0.9, 0);
    snprintf(adir, sizeof adir, "%s", tmp("aug"));
    assert_int_equal(SSM(&out, "augment", "--method", "nrm", "--count", "3", "--seed", "1", "--quiet", "--out", adir,
                         tmp("gin/a.off"), tmp("gin/b.off"), tmp("gin/c.off")), 0); free(out);
    assert_int_equal(SSM(&out, "eval", "--samples", "10", "--quiet", adir), 0);
    assert_non_null(strstr(out, "# 3 shapes")); free(out);
    assert_int_equal(SSM(&out, "augment", "--method", "nrm", "--count", "2", "--seed", "1", "--quiet", "--out", adir,
                         tmp("gin/a.off"), tmp("gin/b.off"), tmp("gin/c.off")), 0); free(out);
    assert_int_not_equal(stat(tmp("aug/aug_0002.vtk"), &st), 0);
    assert_int_equal(stat(tmp("aug/aug_0002.vtk.stale"), &st), 0);
    assert_int_equal(stat(tmp("aug/aug_0001.vtk"), &st), 0);
    assert_int_not_equal(stat(tmp("aug/aug_0001.vtk.stale"), &st), 0);
    assert_int_equal(SSM(&out, "eval", "--samples", "10", "--quiet", adir), 0);
    assert_non_null(strstr(out, "# 2 shapes")); free(out);
    /* a rerun that fails (an input is not a mesh): nothing of the earlier run looks current */
    { FILE *f = fopen(tmp("gin/b.off"), "w"); assert_non_null(f); fputs("not a mesh\n", f); fclose(f); }
    assert_int_equal(SSM(&out, "augment", "--method", "nrm", "--count", "2", "--seed", "1", "--quiet", "--out", adir,
                         tmp("gin/a.off"), tmp("gin/b.off"), tmp("gin/c.off")), 1); free(out);
    assert_int_not_equal(stat(tmp("aug/aug_0000.vtk"), &st), 0);
    assert_int_equal(stat(tmp("aug/aug_0000.vtk.stale"), &st), 0);
    assert_int_not_equal(stat(tmp("aug/augment.json"), &st), 0);
    assert_int_equal(SSM(&out, "eval", "--samples", "10", "--quiet", adir), 1);
    assert_non_null(strstr(out, "none there")); free(out);

    /* correspond: two inputs of one name would write one DIR/<name>.vtk: refused, nothing written */
    mkdir(tmp("gin/x"), 0777);
    write_ico(tmp("gin/x/a.off"), 1.05, 0);
    assert_int_equal(SSM(&out, "correspond", "--method", "naive", "--quiet", "--out", tmp("dupc"), tmp("gin/a.off"), tmp("gin/x/a.off"),
                         tmp("gin/c.off")), 2);
    assert_non_null(strstr(out, "same name")); free(out);
    assert_int_not_equal(stat(tmp("dupc"), &st), 0);

    /* synth: a rerun with fewer subjects leaves the earlier bean_02 only as .stale (volume and truth) */
    assert_int_equal(SSM(&out, "synth", "--kind", "bean", "--count", "3", "--vertices", "200", "--spacing", "3", "--quiet", "--out", tmp("syn")), 0); free(out);
    assert_int_equal(SSM(&out, "synth", "--kind", "bean", "--count", "2", "--vertices", "200", "--spacing", "3", "--quiet", "--out", tmp("syn")), 0); free(out);
    assert_int_not_equal(stat(tmp("syn/bean_02.nii.gz"), &st), 0);
    assert_int_equal(stat(tmp("syn/bean_02.nii.gz.stale"), &st), 0);
    assert_int_not_equal(stat(tmp("syn/truth/bean_02.vtk"), &st), 0);
    assert_int_equal(stat(tmp("syn/truth/bean_02.vtk.stale"), &st), 0);
    assert_int_equal(stat(tmp("syn/bean_01.nii.gz"), &st), 0);
    assert_int_not_equal(stat(tmp("syn/bean_01.nii.gz.stale"), &st), 0);
}


/* ---- item 8: same inputs and seed, same bytes, whatever --jobs ------------------------------ */

/* text with the number after every key holding "seconds" set to 0 (timings differ run to run) */
static char *strip_seconds(const char *t)
{
    char *o = strdup(t), *p, *q;
    assert_non_null(o);
    for (p = o; (p = strstr(p, "seconds")) != NULL;) {
        q = p + 7;
        while (*q && *q != '"') q++;
        if (q[0] == '"' && q[1] == ':' && q[2] == ' ') {
            char *r = q + 3, *e = r;
            while (*e && strchr("0123456789.e+-", *e)) e++;
            if (e > r) { *r = '0'; memmove(r + 1, e, strlen(e) + 1); }
        }
        p = q;
    }
    return o;
}

static void assert_files_equal(const char *a, const char *b, int timings)
{
    size_t na, nb;
    unsigned char *da = slurp(a, &na), *db = slurp(b, &nb);
    if (!da || !db) print_error("missing: %s or %s\n", a, b);
    assert_non_null(da); assert_non_null(db);
    if (timings) {
        char *sa = strip_seconds((char *)da), *sb = strip_seconds((char *)db);
        if (strcmp(sa, sb)) print_error("%s and %s differ\n", a, b);
        assert_string_equal(sa, sb);
        free(sa); free(sb);
    } else {
        if (na != nb || memcmp(da, db, na)) print_error("%s and %s differ\n", a, b);
        assert_int_equal(na, nb);
        assert_memory_equal(da, db, na);
    }
    free(da); free(db);
}

/* every name file of dir a equals the one of dir b */
static void assert_dirs_equal(const char *a, const char *b, const char *const *names, int timings_in_json)
{
    char pa[700], pb[700];
    size_t i;
    for (i = 0; names[i]; i++) {
        size_t l = strlen(names[i]);
        snprintf(pa, sizeof pa, "%s/%s", a, names[i]);
        snprintf(pb, sizeof pb, "%s/%s", b, names[i]);
        assert_files_equal(pa, pb, timings_in_json && l > 5 && !strcmp(names[i] + l - 5, ".json"));
    }
}

static void test_determinism(void **state)
{
    static const char *const synth_files[] = {"bean_00.nii.gz", "bean_01.nii.gz", "bean_02.nii.gz", "truth/bean_00.vtk",
                                              "truth/bean_02.vtk", "truth.json", NULL};
    static const char *const corr_files[] = {"bean_00.vtk", "bean_01.vtk", "bean_02.vtk", "qc.json", NULL};
    static const char *const build_files[] = {"naive/bean_01.vtk", "naive/model.ssm", "naive/mean.vtk", "naive/qc.json", "metrics.json", NULL};
    /* every command taking --seed or --jobs, and what covers it here */
    static const char *const covered[] = {"eval", "sample", "augment", "synth", "correspond", "build", "template",
                                          "demo", NULL};
    char *out, *o2, t[4][600];
    char m1[600], m2[600];   /* copies: tmp()'s buffers rotate */
    int jobs_methods = 0;
    (void)state;
    mkdir(tmp("det"), 0777);
    snprintf(m1, sizeof m1, "%s", tmp("det/m1")); snprintf(m2, sizeof m2, "%s", tmp("det/m2"));
    {   /* a command whose usage gains --seed or --jobs must be added here */
        strset names = {0, 0, 0}, lines = {0, 0, 0};
        size_t i;
        commands(&names, &lines);
        for (i = 0; i < names.n; i++) {
            char *a[] = {names.s[i], (char *)"--help", NULL};
            const char *const *c;
            int known = 0;
            assert_int_equal(run_ssm(a, &out), 0);
            for (c = covered; *c; c++) known |= !strcmp(*c, names.s[i]);
            if ((strstr(out, "--seed") || strstr(out, "--jobs")) && !known) { print_error("ssm %s takes --seed/--jobs: add it to test_determinism\n", names.s[i]); fail(); }
            free(out);
        }
        set_free(&names); set_free(&lines);
    }
    /* synth: twice, the same bytes */
    snprintf(t[0], sizeof t[0], "%s", tmp("det/s1")); snprintf(t[1], sizeof t[1], "%s", tmp("det/s2"));
    assert_int_equal(SSM(&out, "synth", "--kind", "bean", "--count", "3", "--seed", "5", "--vertices", "200", "--spacing", "2", "--quiet", "--out", t[0]), 0); free(out);
    assert_int_equal(SSM(&out, "synth", "--kind", "bean", "--count", "3", "--seed", "5", "--vertices", "200", "--spacing", "2", "--quiet", "--out", t[1]), 0); free(out);
    assert_dirs_equal(t[0], t[1], synth_files, 0);
    {
        char v0[700], v1[700], v2[700], s0[700], s1[700], s2[700];
        snprintf(v0, sizeof v0, "%s/bean_00.nii.gz", t[0]); snprintf(v1, sizeof v1, "%s/bean_01.nii.gz", t[0]); snprintf(v2, sizeof v2, "%s/bean_02.nii.gz", t[0]);
        snprintf(s0, sizeof s0, "%s/truth/bean_00.vtk", t[0]); snprintf(s1, sizeof s1, "%s/truth/bean_01.vtk", t[0]); snprintf(s2, sizeof s2, "%s/truth/bean_02.vtk", t[0]);
        /* eval --seed: the same figures twice */
        assert_int_equal(SSM(&out, "eval", "--json", "--seed", "7", "--samples", "200", "--quiet", s0, s1, s2), 0);
        assert_int_equal(SSM(&o2, "eval", "--json", "--seed", "7", "--samples", "200", "--quiet", s0, s1, s2), 0);
        assert_string_equal(out, o2); free(out); free(o2);
        /* sample --seed from one model, twice */
        assert_int_equal(SSM(&out, "model", "--quiet", "--out", tmp("det/m.ssm"), s0, s1, s2), 0); free(out);
        assert_int_equal(SSM(&out, "sample", "--model", tmp("det/m.ssm"), "--count", "2", "--seed", "3", "--like", s0, "--quiet", "--out", m1), 0);
        assert_int_equal(SSM(&o2, "sample", "--model", tmp("det/m.ssm"), "--count", "2", "--seed", "3", "--like", s0, "--quiet", "--out", m2), 0);
        {   /* the same b printed for each, the directories apart */
            char *p;
            for (p = out; (p = strstr(p, "/m1/")) != NULL; p += 4) p[2] = '2';
            assert_string_equal(out, o2);
        }
        free(out); free(o2);
        { static const char *const f[] = {"sample_0.vtk", "sample_1.vtk", NULL}; assert_dirs_equal(m1, m2, f, 0); }
        {   /* a rerun with fewer samples leaves no earlier sample_1.vtk looking current */
            struct stat st;
            char p1[700], p1s[700];
            assert_int_equal(SSM(&out, "sample", "--model", tmp("det/m.ssm"), "--count", "1", "--seed", "3", "--like", s0, "--quiet", "--out", m1), 0); free(out);
            snprintf(p1, sizeof p1, "%s/sample_1.vtk", m1); snprintf(p1s, sizeof p1s, "%s/sample_1.vtk.stale", m1);
            assert_int_not_equal(stat(p1, &st), 0);
            assert_int_equal(stat(p1s, &st), 0);
            snprintf(p1, sizeof p1, "%s/sample_0.vtk", m1); snprintf(p1s, sizeof p1s, "%s/sample_0.vtk.stale", m1);
            assert_int_equal(stat(p1, &st), 0);
            assert_int_not_equal(stat(p1s, &st), 0);
        }
        /* augment --seed, twice */
        assert_int_equal(SSM(&out, "augment", "--method", "nrm", "--count", "2", "--seed", "3", "--quiet", "--out", tmp("det/a1"), s0, s1, s2), 0); free(out);
        assert_int_equal(SSM(&out, "augment", "--method", "nrm", "--count", "2", "--seed", "3", "--quiet", "--out", tmp("det/a2"), s0, s1, s2), 0); free(out);
        { static const char *const f[] = {"aug_0000.vtk", "aug_0001.vtk", "augment.json", NULL}; assert_dirs_equal(tmp("det/a1"), tmp("det/a2"), f, 0); }
        /* correspond --jobs 1 and 2: the same meshes and qc.json (but its timings) */
        {
            static const char *const methods[] = {"naive", "nicp", "gadsm", "demons", "uniform", "spharm", NULL};
            size_t k;
            for (k = 0; methods[k]; k++) {
                char d1[700], d2[700];
                int vol = !strcmp(methods[k], "gadsm");
                if (strcmp(methods[k], "naive") && getenv("SHAPEKIT_SANITIZED")) {
                    /* the --jobs paths are the tool's, the same for every method: the sanitized
                       build checks them on naive; the others cost 5-40 s each under ASan */
                    print_message("  correspond --method %s --jobs: plain build only (seconds under ASan)\n", methods[k]);
                    continue;
                }
                snprintf(d1, sizeof d1, "%s/%s_j1", tmp("det"), methods[k]); snprintf(d2, sizeof d2, "%s/%s_j2", tmp("det"), methods[k]);
                if (vol) {
                    assert_int_equal(SSM(&out, "correspond", "--method", "gadsm", "--template", s0, "--groupwise", "0", "--no-turn-search",
                                         "--jobs", "1", "--quiet", "--out", d1, v0, v1, v2), 0); free(out);
                    assert_int_equal(SSM(&out, "correspond", "--method", "gadsm", "--template", s0, "--groupwise", "0", "--no-turn-search",
                                         "--jobs", "2", "--quiet", "--out", d2, v0, v1, v2), 0); free(out);
                } else if (!strcmp(methods[k], "demons") || !strcmp(methods[k], "uniform")) {
                    assert_int_equal(SSM(&out, "correspond", "--method", methods[k], "--count", "42", "--jobs", "1", "--quiet", "--out", d1, s0, s1, s2), 0); free(out);
                    assert_int_equal(SSM(&out, "correspond", "--method", methods[k], "--count", "42", "--jobs", "2", "--quiet", "--out", d2, s0, s1, s2), 0); free(out);
                } else if (!strcmp(methods[k], "spharm")) {
                    assert_int_equal(SSM(&out, "correspond", "--method", "spharm", "--degree", "4", "--level", "2", "--jobs", "1", "--quiet", "--out", d1, s0, s1, s2), 0); free(out);
                    assert_int_equal(SSM(&out, "correspond", "--method", "spharm", "--degree", "4", "--level", "2", "--jobs", "2", "--quiet", "--out", d2, s0, s1, s2), 0); free(out);
                } else {
                    assert_int_equal(SSM(&out, "correspond", "--method", methods[k], "--no-turn-search", "--jobs", "1", "--quiet", "--out", d1, s0, s1, s2), 0); free(out);
                    assert_int_equal(SSM(&out, "correspond", "--method", methods[k], "--no-turn-search", "--jobs", "2", "--quiet", "--out", d2, s0, s1, s2), 0); free(out);
                }
                assert_dirs_equal(d1, d2, corr_files, 1);
                jobs_methods++;
            }
        }
        /* template --jobs 1 and 2: the same template file */
        {
            char f1[700], f2[700];
            unsigned char *b1, *b2;
            size_t n1, n2;
            snprintf(f1, sizeof f1, "%s", tmp("det/t1.txt")); snprintf(f2, sizeof f2, "%s", tmp("det/t2.txt"));
            assert_int_equal(SSM(&out, "template", "--method", "naive", "--no-turn-search", "--jobs", "1", "--out", f1, s0, s1, s2), 0); free(out);
            assert_int_equal(SSM(&out, "template", "--method", "naive", "--no-turn-search", "--jobs", "2", "--out", f2, s0, s1, s2), 0); free(out);
            b1 = tu_read_file(f1, &n1); b2 = tu_read_file(f2, &n2);
            assert_non_null(b1); assert_non_null(b2);
            assert_int_equal(n1, n2);
            assert_memory_equal(b1, b2, n1);
            free(b1); free(b2);
        }
        /* build --jobs 1 and 2 */
        assert_int_equal(SSM(&out, "build", "--method", "naive", "--jobs", "1", "--samples", "50", "--quiet", "--out", tmp("det/b1"), s0, s1, s2), 0); free(out);
        assert_int_equal(SSM(&out, "build", "--method", "naive", "--jobs", "2", "--samples", "50", "--quiet", "--out", tmp("det/b2"), s0, s1, s2), 0); free(out);
        assert_dirs_equal(tmp("det/b1"), tmp("det/b2"), build_files, 1);
    }
    /* demo in its quick form (--count 3 --method naive --spacing 2: about 4 s), --jobs 1 then 2
       into the same DIR (its paths are in qc.json), the first run moved aside: the same
       volumes, truth, meshes, model, qc.json and metrics.json (but timings), the same stdout */
    if (getenv("SHAPEKIT_SANITIZED")) print_message("  demo --jobs: plain build only (a minute under ASan)\n");
    else {
        static const char *const demo_files[] = {"synthetic/volumes/bean_00.nii.gz", "synthetic/volumes/bean_02.nii.gz",
                                                 "synthetic/volumes/truth.json", "synthetic/naive/bean_01.vtk", "synthetic/naive/model.ssm",
                                                 "synthetic/naive/mean.vtk", "synthetic/naive/qc.json", "synthetic/metrics.json", NULL};
        char dd[700], dd1[700];
        snprintf(dd, sizeof dd, "%s", tmp("det/demo")); snprintf(dd1, sizeof dd1, "%s", tmp("det/demo_j1"));
        assert_int_equal(SSM(&out, "demo", "--count", "3", "--adrenal", "0", "--method", "naive", "--spacing", "2", "--jobs", "1", "--quiet",
                             "--out", dd), 0);
        assert_int_equal(rename(dd, dd1), 0);
        assert_int_equal(SSM(&o2, "demo", "--count", "3", "--adrenal", "0", "--method", "naive", "--spacing", "2", "--jobs", "2", "--quiet",
                             "--out", dd), 0);
        assert_string_equal(out, o2); free(out); free(o2);
        assert_dirs_equal(dd1, dd, demo_files, 1);
    }
    assert_true(jobs_methods >= (getenv("SHAPEKIT_SANITIZED") ? 1 : 6));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_help_and_version),
        cmocka_unit_test(test_usage_flags_accepted),
        cmocka_unit_test(test_accepted_flags_in_usage),
        cmocka_unit_test(test_readme_matches_usage),
        cmocka_unit_test(test_inputs_never_modified),
        cmocka_unit_test(test_stale_outputs_and_manifest),
        cmocka_unit_test(test_no_silent_geometry),
        cmocka_unit_test(test_stale_groom_and_augment),
        cmocka_unit_test(test_determinism),
    };
    return cmocka_run_group_tests(tests, setup_dir, teardown_dir);
}
