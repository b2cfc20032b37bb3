/* Internal to the ssm tool: shared helpers for the command files. */
#ifndef SSM_CLI_H
#define SSM_CLI_H
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

/* Each command: argc/argv after the command name; returns the process exit status. */
typedef int (*cli_cmd_fn)(int argc, char **argv);
int cmd_eval(int argc, char **argv);
int cmd_model(int argc, char **argv);
int cmd_sample(int argc, char **argv);
int cmd_project(int argc, char **argv);
int cmd_demo(int argc, char **argv);
int cmd_surface(int argc, char **argv);
int cmd_simplex(int argc, char **argv);
int cmd_register(int argc, char **argv);
int cmd_correspond(int argc, char **argv);
int cmd_synth(int argc, char **argv);
int cmd_groom(int argc, char **argv);
int cmd_posterior(int argc, char **argv);   /* cmd_posterior.c */
int cmd_complete(int argc, char **argv);
int cmd_fit(int argc, char **argv);
int cmd_segment(int argc, char **argv);
int cmd_dice(int argc, char **argv);
/* ssm eval --segment DIR (cmd_fit.c): leave-one-out fitting of the model of the other shapes to
   each shape's label volume DIR/<name>.nii.gz; init "gmm" (NULL) or "mean". Exit status. */
int cli_eval_segment(int nf, char **files, const char *dir, const char *init, int json);

/* A surface in world coordinates, from a mesh file or (by extension) a label volume. */
typedef struct cli_surf { double *v; size_t nv; uint32_t *t; size_t nt; } cli_surf;
int cli_is_volume_path(const char *path);
/* a[n / 2] after sorting a (n >= 1) in place, ascending: the (upper) median. */
double cli_median_sort(double *a, size_t n);
int cli_load_surface(const char *cmd, const char *path, cli_surf *s);
/* As cli_load_surface; for a label volume, groom (largest 6-connected component + cavities
   filled) and/or make the surface genus 0 (smesh_genus0_surface). Meshes are used as given. */
int cli_load_surface_groomed(const char *cmd, const char *path, cli_surf *s, int groom, int genus0);
void cli_surf_free(cli_surf *s);
/* 1 when s is a closed edge-manifold; else 0 and why ("open surface (160 boundary edges ...)"). */
int cli_surf_closed(const cli_surf *s, char *why, size_t n);
/* Index of the ok shape nearest the mean after similarity GPA of the ok shapes (K x 3N). */
size_t cli_nearest_to_mean(const double *X, size_t K, size_t N, const int *ok);
/* Template surface from a label volume, coarsened to about target_faces triangles (cmd_gadsm.c). */
typedef struct cli_template_opts { int smooth; size_t target_faces; int groom; int genus0; } cli_template_opts;
int cli_template_surface(const char *path, const cli_template_opts *o, cli_surf *out, char *err, size_t en);

/* Options of `ssm correspond` shared by its methods (zero/NULL = default). */
typedef struct cli_corr_opts {
    const char *out, *tmpl, *ext;   /* output directory, template path (NULL: automatic), ".vtk" */
    size_t jobs;                    /* worker processes, 1 = in process */
    const char *preset, *search;    /* gadsm: default|paper, normal|window */
    double alpha, beta;             /* gadsm evolution weights, 0 = default */
    int groom;                      /* 1: largest component + cavities, genus-0 template */
    int nicp;                       /* gadsm: non-rigid ICP before the evolution */
    int placement;                  /* CLI_PLACE_* */
    int no_evolve;                  /* gadsm, the VFC evolution after NICP: 0 default (off; the paper
                                       preset on), 1 off (--no-evolve), -1 on (--evolve) */
    int no_turn;                    /* skip the curvature-guided turn search after placement */
    int groupwise;                  /* template re-estimation rounds after the pairwise stage */
    int entropy_steps;              /* groupwise entropy steps after those rounds, 0 = none */
    size_t template_faces;          /* triangles of a template made from a volume, 0 = 5000 */
    int allow_open;                 /* nicp/naive: accept open or non-manifold surfaces (--allow-open) */
    int reflect;                    /* --reflect: 1 auto (each subject or its mirror image, the better
                                       placed), 2 a list (reflect_list) */
    const signed char *reflect_list;   /* --reflect FILE: per input 1 = mirror it, 0 = as given */
    const char *template_out;       /* ssm template: write the chosen template's file here after the
                                       first pass and stop (cmd_scale.c), NULL otherwise */
    const char *canon;              /* the options that decide the outputs, canonical (cli_corr_canon) */
} cli_corr_opts;
/* ssm correspond (cmd_register.c) with template_out: ssm template's run (cmd_scale.c). */
int cli_correspond_run(int argc, char **argv, const char *template_out);
/* Template files of ssm template (cmd_scale.c): a text file naming the input chosen (its real
   path, size and CRC-32, checked on use), the method and the canonical options. _write: 0, or
   -1 after a message. _is: 1 when path starts with the file's magic line. _read: the source path
   and the canonical options; -1 after a message naming path (unreadable, malformed, or the
   source changed since). */
int cli_template_file_write(const char *path, const char *source, const char *canon, size_t K);
int cli_template_file_is(const char *path);
int cli_template_file_read(const char *path, char *source, size_t sn, char *canon, size_t cn);
/* ssm template / gram (cmd_scale.c) */
int cmd_template(int argc, char **argv);
int cmd_gram(int argc, char **argv);
/* ssm model --merge SHARD... (cmd_scale.c), called by cmd_model; and ssm model --reference R
   (single-process, every shape aligned to R then PCA). Exit status. */
int cli_model_merge(int argc, char **argv);
/* Stream writing with the all-or-nothing rule of cli_write_atomic: cli_atomic_open creates
   <path>.tmp.<pid> (its name into tmp, n bytes); cli_atomic_commit closes and renames it onto
   path (0), or removes it (-1, message in err); cli_atomic_abort closes and removes it. */
FILE *cli_atomic_open(const char *path, char *tmp, size_t n, char *err, size_t errn);
int cli_atomic_commit(FILE *f, const char *tmp, const char *path, char *err, size_t errn);
void cli_atomic_abort(FILE *f, const char *tmp);
int cmd_correspond_gadsm(int argc, char **argv, const cli_corr_opts *co);
/* ssm correspond --method spharm (cmd_spharm.c); 0 with *handled = 0 when argv names another method */
int cmd_correspond_spharm(int argc, char **argv, int *handled);
int cli_write_surface(const char *cmd, const char *path, const double *v, size_t nv, const uint32_t *t, size_t nt);

/* Label volume -> marching cubes (world coordinates, direction cosines applied) -> Taubin. */
/* label 0: any non-zero, and then a volume with several labels is refused unless all_labels */
typedef struct cli_surface_opts { int smooth; int label; int groom; int genus0; int all_labels, label_hint; } cli_surface_opts;
int cli_surface_from_volume(const char *cmd, const char *path, const cli_surface_opts *o,
                            double **pts, size_t *np, uint32_t **tris, size_t *nt);

/* Exit codes shared by all commands. */
enum { CLI_OK = 0, CLI_EFAIL = 1, CLI_EUSAGE = 2 };

/* "dir/case07.nii.gz" -> "case07" (base name without any extension). out must hold n bytes. */
void cli_basename_noext(char *out, size_t n, const char *path);
/* Join dir and name + ext into out; returns 0, or -1 when it does not fit. */
int cli_join(char *out, size_t n, const char *dir, const char *name, const char *ext);
/* mkdir -p; returns 0 on success. */
int cli_mkdirs(const char *dir);
/* Write a whole buffer to path atomically (temporary file in the same directory, then rename).
   Returns 0, or -1 with errno-based message in err. */
int cli_write_atomic(const char *path, const void *data, size_t size, char *err, size_t errn);

/* Parse helpers: return 0 on success, print a one-line message and return -1 otherwise. */
int cli_parse_size(const char *opt, const char *s, size_t *out, size_t lo, size_t hi);
/* --format FMT -> ext ".FMT" (n bytes); -1 after "ssm CMD: unknown --format FMT" when no writer
   knows it. */
int cli_format_ext(const char *cmd, const char *fmt, char *ext, size_t n);
/* 1 when the first --method among argv names one of names (NULL-terminated), else 0. */
int cli_method_is(int argc, char **argv, const char *const *names);
/* qc.json of a correspond run, written to DIR/qc.json.tmp and renamed when complete, so an
   interrupted run leaves nothing that looks finished. cli_qc_open: the open file (qcpath and tmp
   filled), or NULL with the message printed. cli_qc_close: closes and renames (-1, message
   printed, when that fails; the .tmp is then removed), then prints the summary line of failed
   subjects and, when flagged >= 0, of flagged ones (a command with its own list passes -1). */
FILE *cli_qc_open(const char *cmd, const char *dir, char *qcpath, size_t qn, char *tmp, size_t tn);
int cli_qc_close(const char *cmd, FILE *f, const char *tmp, const char *qcpath, int failures, long flagged, size_t K);
int cli_parse_u64(const char *opt, const char *s, uint64_t *out);
int cli_parse_double(const char *opt, const char *s, double *out);

/* Shapes: read K meshes with equal vertex counts into a K x 3N row-major matrix (malloc'd).
   On failure prints "ssm <cmd>: <file>: <reason>" and returns -1. tris (optional) receives
   the first shape's triangles (malloc'd; may be NULL with nt 0). */
int cli_load_shapes(const char *cmd, int nfiles, char **files, double **X, size_t *N,
                    uint32_t **tris, size_t *nt);

/* Volume frames: q = spacing .* index (axis-aligned), world = origin + D q (D row-major 3x3,
   columns the axis directions). */
void cli_frame_to_world(double *p, size_t n, const double origin[3], const double D[9]);
/* out = T in for n points (T row-major 4x4 affine, last row ignored); out may equal in. */
void cli_apply_affine(double *out, const double *in, size_t n, const double T[16]);
double cli_det3(const double D[9]);
/* A mesh from q to world: the points by cli_frame_to_world, and the winding flipped when D is
   left-handed (det < 0), so the triangles stay counter-clockwise seen from outside. */
void cli_mesh_to_world(double *p, size_t n, uint32_t *t, size_t nt, const double origin[3], const double D[9]);

/* Minimal JSON output onto a FILE. */
void cli_json_array(FILE *f, const char *key, const double *v, size_t n, int last);
void cli_json_size_array(FILE *f, const char *key, const size_t *v, size_t n, int last);
void cli_json_string(FILE *f, const char *s);

extern int cli_quiet; /* progress on stderr unless --quiet */
void cli_progress(const char *fmt, ...);
/* A whole file, NUL-terminated (malloc'd; *n its length), or NULL (unreadable, out of memory). */
char *cli_read_text_file(const char *path, size_t *n);
/* Seconds on the monotonic clock (for durations). */
double cli_now(void);

/* Inputs are never modified (docs/cli.md). cli_check_io refuses (a message naming both, -1)
   when an output file is an input (same device and inode, after symlinks) or an output
   directory holds an input at any depth (or is an input directory); nothing is written before.
   cli_check_argv takes them from a command line: the value of --out is the output (a directory
   when one exists there), every other argument naming an existing file or directory an input;
   main.c calls it for every command. */
int cli_check_io(const char *cmd, char *const *in, size_t nin, char *const *out_files, size_t nof,
                 char *const *out_dirs, size_t nod);
int cli_check_argv(const char *cmd, int argc, char **argv);
/* -1 with a message when an option (an argument "--name") is given twice, unless it is in the
   NULL-terminated list repeatable. */
int cli_check_repeats(const char *cmd, int argc, char **argv, const char *const *repeatable);
/* A run's per-subject outputs in DIR = the --out of argv (ssm correspond). cli_outputs_begin,
   before anything is written: the files an earlier run listed in DIR/qc.json (its "files", else
   every "output"), DIR/<name>.<--format> of each input file and DIR/qc.json are renamed to
   <file>.stale, so nothing of an earlier run looks current (a subject that now fails keeps only
   <name>.vtk.stale, which no DIR/<name>.vtk glob takes). cli_outputs_restore undoes that (a usage
   error: nothing ran). cli_outputs_end, after the method wrote DIR/qc.json: removes the .stale
   copies of what was written again and appends "files" (the manifest: the outputs of this run
   that exist) to qc.json. */
typedef struct cli_run_files { const char *dir; char **moved; unsigned char *renamed; size_t n; } cli_run_files;
void cli_outputs_begin(const char *cmd, int argc, char **argv, cli_run_files *rf);
/* As cli_outputs_begin with the outputs DIR/<name>.<ext> for each ext of the NULL-terminated
   exts (ssm groom: nii.gz and vtk) instead of the --format one. */
void cli_outputs_begin_ext(const char *cmd, int argc, char **argv, const char *const *exts, cli_run_files *rf);
/* Numbered outputs (ssm augment: aug_NNNN.<fmt>): every file prefix* of dir (but .stale ones
   and writers' temporaries) and the file manifest (NULL: none) renamed <file>.stale; then
   cli_outputs_end / cli_outputs_restore as above. */
void cli_outputs_begin_prefix(const char *cmd, const char *dir, const char *prefix, const char *manifest, cli_run_files *rf);
/* The manifest member `"files": [...]` onto f: the names (files of dir; NULL entries skipped)
   that exist now, i.e. were written. Returns how many were listed. A reader finds it
   (cli_manifest_list) when it starts a line indented by two spaces. */
int cli_write_manifest_list(FILE *f, const char *dir, char *const *names, size_t n);
void cli_outputs_restore(cli_run_files *rf);
int cli_outputs_end(const char *cmd, cli_run_files *rf);
/* Every file prefix*ext of dir (an earlier run's numbered outputs, ssm sample) renamed
   <file>.stale before a run writes its own, so a rerun with fewer leaves none looking current. */
void cli_mark_stale_prefix(const char *cmd, const char *dir, const char *prefix, const char *ext);
/* The names (files of dir) listed in dir/qc.json's "files" (no qc.json: dir/augment.json's);
   with any_output, a qc.json without that list gives every "output". -1 when there is no
   manifest file (or no list). Freed with cli_names_free. */
int cli_manifest_list(const char *dir, char ***names, size_t *n, int any_output);
void cli_names_free(char **names, size_t n);
/* Shape arguments: a directory stands for the mesh files of its manifest (ssm eval DIR; volumes
   listed by ssm groom are left out).
   *files is replaced by a malloc'd list (strings malloc'd when expanded; free with
   cli_expand_free). -1 after a message. */
int cli_expand_dirs(const char *cmd, int *nf, char ***files, char ***owned, size_t *nowned);
void cli_expand_free(char **owned, size_t nowned);
/* -1 with a message when path (the value of option opt) is missing, a directory or not a regular
   file. */
int cli_check_file(const char *cmd, const char *opt, const char *path);
/* "ssm cmd: the K shapes ...": a failure of a population (ssm_pca.h), naming no single file. */
void cli_shapes_error(const char *cmd, int degenerate, const char *reason, size_t K);
/* A label volume with several non-zero labels and neither label (L > 0) nor all chosen: -1 with
   err "holds several labels (1, 2); <hint>" (hint NULL: extract one with ssm groom --label L). */
#define CLI_LABEL_HINT "give --label L for one structure, or --labels all to merge them into one foreground"
int cli_check_labels(const float *data, size_t n, int label, int all, const char *hint, char *err, size_t en);
/* Progress lines that redraw in place ("\r") on a terminal only: on a log each is a line. */
int cli_progress_tty(void);

/* Grid-stratified subset of n points (3 each): one point per occupied cubic cell (the one nearest
   the cell centre, ties by index), the cell size tuned (at most 8 rounds) so the count lands
   within 10% of target. Used for GMM-L2 subsets: on near-identical beans (gadsm's affine
   placement, final scale 0.1 ~ 1.7 mm) random subsets of 500 / 1000 / 2000 points per set left
   2.9 / 1.2 / 0.3 mm of error and every point 0.17 mm; grid subsets of 500 / 1000 points
   1.2 / 0.4 mm, i.e. about the accuracy of twice as many random points (in gmm_reg.h's own
   test geometry the gain was smaller, 0.082 vs 0.098 relative error at 500). Writes the chosen indices in increasing order to idx (room for n); returns their
   count (n itself, all indices, when n <= target); 0 = out of memory. Deterministic. */
size_t cli_grid_subsample(const double *pts, size_t n, size_t target, size_t *idx);
/* The points of cli_grid_subsample's subset, copied into a malloc'd array (3 per point, caller
   frees); *count = their number. NULL when out of memory (or n == 0). */
double *cli_grid_subset_points(const double *pts, size_t n, size_t target, size_t *count);

/* Placement of a template's points (moving) on a subject's surface points (fixed), shared by
   every correspondence method (place.c). CLI_PLACE_MULTI: gmm_reg.h's gmmreg_place (several
   starts, GMM-L2 affine, chosen by the symmetric nearest-neighbour distance);
   CLI_PLACE_SIMILARITY: GMM-L2 similarity from the identity (shapekit 0.2's placement). */
enum { CLI_PLACE_MULTI = 0, CLI_PLACE_SIMILARITY = 1, CLI_PLACE_MULTI_SIMILARITY = 2 };
typedef struct cli_place_result {
    double T[16];                        /* moving -> fixed, row-major homogeneous */
    int starts, chosen, affine;
    double start_deg[8], score[8];       /* per start: turn from the identity, score */
    double rotation_deg, chamfer;        /* turn of the result, symmetric NN distance (mm) */
    double turn_deg;                     /* extra turn chosen by the curvature search */
    char desc[48];                       /* e.g. "multistart-affine" */
} cli_place_result;
int cli_place(cli_place_result *res, const double *mv, size_t m, const double *fx, size_t n, int mode,
              char *err, size_t en);
/* Placement onto the surface fx (triangles ft) and onto its mirror image x -> 2 cx - x, the
   better fit kept (mean of the posed points' distance to the surface and the surface points'
   distance to the nearest posed point): 1 the mirror won (res onto the mirrored points), 0 the
   surface as given, -1 after a message. chamfer[0], [1]: the two fits (mm). Multi-start modes. */
int cli_place_reflect(cli_place_result *res, const double *mv, size_t m, const double *fx, size_t n, const uint32_t *ft, size_t nt,
                      double cx, int mode, double chamfer[2], char *err, size_t en);
/* Mirror points across the plane x = cx and reverse every triangle (t may be NULL), so a closed
   surface keeps its outward orientation. */
void cli_mirror_x(double *v, size_t nv, uint32_t *t, size_t nt, double cx);
/* The placement fields of a qc.json subject record (", \"placement_starts\": ..."), into buf
   (n bytes); returns the length written (truncated at n). */
size_t cli_place_json(char *buf, size_t n, const cli_place_result *r);
/* Robust refinement of a placement T (moving -> fixed, 4x4 row-major; in/out) of the moving
   points mv (m) on the fixed surface (fv, fn points; ft, fnt triangles): rotation, one size per
   principal axis of the moving points and translation (9 parameters), by Gauss-Newton on
   point-to-plane distances with Tukey weights times the prior weights mw (per moving point, NULL
   = all 1) (scale from the median residual), so that local
   shape differences (bumps, lobes) do not turn the fit. Returns 0 (T updated; *turn_deg the
   rotation it added, *sigma the final robust scale, mm), -1 out of memory or degenerate (T
   untouched). */
int cli_place_robust(double T[16], const double *mv, const double *mw, size_t m, const double *fv, size_t fn,
                     const uint32_t *ft, size_t fnt, double *turn_deg, double *sigma);

/* The curvature-guided turn after a placement is gmm_reg.h's gmmreg_turn_search; this reads its
   tuning hooks (place.c: SSM_TURN_RANGE, SSM_TURN_POSW) into gmmreg_turn_params' range_deg and
   position_weight. Returns -1 when SSM_TURN_RANGE turns the search off. */
int cli_turn_params(double *range_deg, double *position_weight);

/* QC of a written corresponded mesh against its subject's surface (place.c): vertex distances
   (mean, 95th percentile, max, mm), faces whose normal opposes the subject's at their centre,
   degenerate faces. cli_qc_flags: the reasons a subject is out of bounds, "; "-separated. */
typedef struct cli_qc { int valid; double mean_mm, p95_mm, max_mm; size_t flipped, degenerate, faces; } cli_qc;
#define CLI_QC_MEAN_MM 0.5        /* half a voxel at 1 mm */
#define CLI_QC_MAX_MM 3.0
#define CLI_QC_FLIPPED 0.05       /* fraction of the written faces opposing the subject's normal */
#define CLI_QC_FOLDED 0.02        /* fraction of the simplex vertices folded (gadsm) */
#define CLI_QC_GROOM_REMOVED 0.05 /* fraction of the foreground voxels */
#define CLI_QC_TURN_DEG 45.0
void cli_qc_mesh(const double *v, size_t nv, const uint32_t *t, size_t nt, const cli_surf *subj, cli_qc *q);
int cli_qc_flags(const cli_qc *q, double folded_fraction, double groom_removed, long genus, size_t components, double turn_deg,
                 char *buf, size_t n);

/* The options the sphere methods' parsers (demons, uniform, spharm) share: --quiet, --out DIR,
   --template F, --format F, --no-groom, --jobs N. cli_corr_option: 1 when argv[*a] was one of
   them (*a moved past its value), 0 when not, -1 when its value is bad (said on stderr).
   cli_corr_options_done: 0, or -1 (said) when --out or the inputs are missing or the format is
   unknown; ext receives the output extension. */
typedef struct cli_corr_common { const char *out, *tmpl, *fmt; int groom; size_t jobs; } cli_corr_common;
int cli_corr_option(int argc, char **argv, int *a, cli_corr_common *c);
int cli_corr_options_done(const cli_corr_common *c, int ninputs, char *ext, size_t en);
/* The per-subject state of a correspondence command whose subjects run through cli_run_jobs:
   surfaces, errors, QC flags, the workers' status and results (rcs, outs, bytes), ok, skip
   (unreadable: not run) and QC records, K of each, calloc'd. */
typedef struct cli_subjects {
    size_t K;
    cli_surf *subj;
    char **errs, **flags;
    int *rcs, *ok;
    void **outs;
    size_t *bytes;
    unsigned char *skip;
    cli_qc *q;
} cli_subjects;
/* 0, or -1 out of memory (then every array is NULL). */
int cli_subjects_init(cli_subjects *s, size_t K);
/* Each input's surface (groomed when groom): an unreadable one gets its error and skip[k] = 1;
   load_s (NULL: not timed) receives each load's seconds. */
void cli_subjects_load(cli_subjects *s, char **argv, int groom, double *load_s);
/* Frees the surfaces, strings, worker outputs and arrays; s zeroed. */
void cli_subjects_free(cli_subjects *s);

/* Groupwise step (groupwise.c): X (K x 3N, world) slides on the subjects' surfaces to lower the
   shape entropy of the population; adjacency (CSR: adj[adj_start[i] .. adj_start[i+1]) the
   neighbours of point i) smooths the steps. Subjects with ok[k] == 0 are left out. */
typedef struct cli_gw_opts {
    int iterations;       /* steps */
    double alpha0, alpha1;/* alpha as a fraction of the mean mode variance, first and last step */
    double step;          /* fraction of the entropy step taken (1 = the full shrinkage) */
    int smooth;           /* neighbour-averaging passes over each step field */
    double max_step_mm;   /* cap of a point's move per step */
    double rigid_deg;     /* > 0: each subject's step is only the rotation (about its centroid)
                             that best fits its tangential step field, at most this many degrees
                             per step: the points slide on the surface as one body */
} cli_gw_opts;
typedef struct cli_gw_info { int iterations; double entropy_start, entropy_end, rms_move_mm; } cli_gw_info;
int cli_groupwise(double *X, size_t K, size_t N, const int *ok, const cli_surf *surf, const uint32_t *adj_start,
                  const uint32_t *adj, const cli_gw_opts *o, cli_gw_info *info, char *err, size_t en);
/* Defaults for `steps` steps (tuning hooks: SSM_GW_ALPHA0, SSM_GW_ALPHA1, SSM_GW_STEP,
   SSM_GW_SMOOTH, SSM_GW_MAXSTEP in the environment). */
void cli_gw_defaults(cli_gw_opts *o, int steps);
/* The Procrustes mean and per-point variance are gmm_reg.h's gmmreg_procrustes_mean and
   gmmreg_procrustes_point_var. */
/* Symmetric eigen-decomposition of a small n x n matrix by cyclic Jacobi (a destroyed; w the
   eigenvalues, v the eigenvectors in columns, row major). */
void cli_jacobi(double *a, size_t n, double *w, double *v);
/* Vertex adjacency (CSR, malloc'd) of a triangle mesh. */
int cli_adjacency_from_tris(const uint32_t *t, size_t nt, size_t nv, uint32_t **start, uint32_t **adj);
#endif
