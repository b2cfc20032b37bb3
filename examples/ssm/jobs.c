/* Per-subject work in worker processes, the results passed back through files (jobs.h). */
#define _POSIX_C_SOURCE 200809L
#include "jobs.h"
#include "cli.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

/* <workdir>/<k>.bin: int rc, size_t bytes, then the bytes */
static int job_path(char *p, size_t n, const char *workdir, size_t k)
{
    int w = snprintf(p, n, "%s/%lu.bin", workdir, (unsigned long)k);
    return w < 0 || (size_t)w >= n ? -1 : 0;
}

static void job_write(const char *workdir, size_t k, int rc, const void *out, size_t bytes)
{
    char path[4400], tmp[4420];
    FILE *f;
    if (job_path(path, sizeof path, workdir, k)) return;
    snprintf(tmp, sizeof tmp, "%s.part", path);
    f = fopen(tmp, "wb");
    if (!f) return;
    if (fwrite(&rc, sizeof rc, 1, f) == 1 && fwrite(&bytes, sizeof bytes, 1, f) == 1 &&
        (!bytes || fwrite(out, 1, bytes, f) == bytes) && fclose(f) == 0) {
        rename(tmp, path);   /* whole or nothing: a worker killed mid-write leaves no result */
        return;
    }
    remove(tmp);
}

static void job_read(const char *workdir, size_t k, int *rc, void **out, size_t *bytes)
{
    char path[4400];
    FILE *f;
    size_t n = 0;
    *rc = -1; *out = NULL; *bytes = 0;
    if (job_path(path, sizeof path, workdir, k) || !(f = fopen(path, "rb"))) return;
    if (fread(rc, sizeof *rc, 1, f) == 1 && fread(&n, sizeof n, 1, f) == 1) {
        void *b = n ? malloc(n) : NULL;
        if (!n || (b && fread(b, 1, n, f) == n)) { *out = b; *bytes = n; }
        else { free(b); *rc = -1; }
    } else *rc = -1;
    fclose(f);
    remove(path);
}

int cli_run_jobs(size_t K, size_t jobs, const char *workdir, const unsigned char *skip, cli_job_fn fn,
                 void *user, int *rc, void **out, size_t *bytes)
{
    size_t k, j, started = 0;
    for (k = 0; k < K; k++) { rc[k] = -1; out[k] = NULL; bytes[k] = 0; }
    if (jobs > K) jobs = K;
    if (jobs <= 1) {
        for (k = 0; k < K; k++) if (!skip || !skip[k]) rc[k] = fn(k, user, &out[k], &bytes[k]);
        return 0;
    }
    if (cli_mkdirs(workdir)) return -1;
    fflush(stdout); fflush(stderr);
    for (j = 0; j < jobs; j++) {
        pid_t pid = fork();
        if (pid < 0) break;
        if (pid == 0) {
            for (k = j; k < K; k += jobs) {
                void *o = NULL;
                size_t b = 0;
                int r;
                if (skip && skip[k]) continue;
                r = fn(k, user, &o, &b);
                job_write(workdir, k, r, o, b);
                free(o);
            }
            fflush(stderr);
            _exit(0);
        }
        started++;
    }
    while (wait(NULL) > 0) {}
    if (!started) {   /* no worker at all: everything here, in order */
        rmdir(workdir);
        for (k = 0; k < K; k++) if (!skip || !skip[k]) rc[k] = fn(k, user, &out[k], &bytes[k]);
        return 0;
    }
    if (started < jobs) {
        /* the workers that started did their share; the rest is done here */
        for (j = started; j < jobs; j++)
            for (k = j; k < K; k += jobs) {
                void *o = NULL;
                size_t b = 0;
                if (skip && skip[k]) continue;
                job_write(workdir, k, fn(k, user, &o, &b), o, b);
                free(o);
            }
    }
    for (k = 0; k < K; k++) if (!skip || !skip[k]) job_read(workdir, k, &rc[k], &out[k], &bytes[k]);
    rmdir(workdir);
    return 0;
}

int cli_subjects_init(cli_subjects *s, size_t K)
{
    memset(s, 0, sizeof *s);
    s->K = K;
    s->subj = (cli_surf *)calloc(K ? K : 1, sizeof *s->subj);
    s->errs = (char **)calloc(K ? K : 1, sizeof *s->errs);
    s->flags = (char **)calloc(K ? K : 1, sizeof *s->flags);
    s->rcs = (int *)calloc(K ? K : 1, sizeof *s->rcs);
    s->ok = (int *)calloc(K ? K : 1, sizeof *s->ok);
    s->outs = (void **)calloc(K ? K : 1, sizeof *s->outs);
    s->bytes = (size_t *)calloc(K ? K : 1, sizeof *s->bytes);
    s->skip = (unsigned char *)calloc(K ? K : 1, 1);
    s->q = (cli_qc *)calloc(K ? K : 1, sizeof *s->q);
    if (s->subj && s->errs && s->flags && s->rcs && s->ok && s->outs && s->bytes && s->skip && s->q) return 0;
    cli_subjects_free(s);
    return -1;
}

void cli_subjects_load(cli_subjects *s, char **argv, int groom, double *load_s)
{
    size_t k;
    for (k = 0; k < s->K; k++) {
        double t0 = cli_now();
        if (cli_load_surface_groomed("correspond", argv[k], &s->subj[k], groom, groom)) {
            free(s->errs[k]); s->errs[k] = strdup("could not read or extract a surface"); s->skip[k] = 1;
        }
        if (load_s) load_s[k] = cli_now() - t0;
    }
}

void cli_subjects_free(cli_subjects *s)
{
    size_t k;
    for (k = 0; k < s->K; k++) {
        if (s->subj) cli_surf_free(&s->subj[k]);
        if (s->errs) free(s->errs[k]);
        if (s->flags) free(s->flags[k]);
        if (s->outs) free(s->outs[k]);
    }
    free(s->subj); free(s->errs); free(s->flags); free(s->rcs); free(s->ok); free(s->outs); free(s->bytes); free(s->skip); free(s->q);
    memset(s, 0, sizeof *s);
}
