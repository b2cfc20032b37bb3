/* Internal to the ssm tool: per-subject work in worker processes (jobs.c), and the commands of
   cmd_demons.c / cmd_augment.c. */
#ifndef SSM_JOBS_H
#define SSM_JOBS_H
#include <stddef.h>

/* One subject's work: fills *out (malloc'd, *bytes long; NULL/0 allowed) and returns 0, or
   non-zero when the subject failed (*out may still hold a message). */
typedef int (*cli_job_fn)(size_t k, void *user, void **out, size_t *bytes);

/* Runs fn for every k < K with skip == NULL or !skip[k]. jobs <= 1: in this process, in order.
   jobs > 1: that many forked workers (subject k in worker k % jobs), each result passed back
   through workdir/<k>.bin (created, then removed), so the results are the same bytes whatever
   the job count as long as fn is a pure function of k. rc[k] = fn's return (-1 when a worker
   died before writing it), out[k] / bytes[k] = its result (caller frees each out[k]).
   Returns 0, or -1 when workdir cannot be made (nothing ran). When fork fails the shares of
   the workers not started run in this process. */
int cli_run_jobs(size_t K, size_t jobs, const char *workdir, const unsigned char *skip, cli_job_fn fn,
                 void *user, int *rc, void **out, size_t *bytes);

/* `ssm correspond --method demons|uniform ...` (cmd_demons.c); 0 when argv names neither method
   (*handled = 0), else the exit status. */
int cmd_correspond_sphere(int argc, char **argv, int *handled);
/* ssm correspond: the demons/uniform methods first, then the others (cmd_register.c). */
int cmd_correspond_all(int argc, char **argv);

/* ssm augment (cmd_augment.c). */
int cmd_augment(int argc, char **argv);
/* The artificial shapes listed in dir/augment.json, as paths, and the input path each was made
   from (NULL entries for samples of a model); both freed with cli_augment_files_free. -1 with a
   message on stderr. */
int cli_augment_files(const char *dir, char ***paths, char ***sources, size_t *n);
void cli_augment_files_free(char **paths, size_t n);

#endif
