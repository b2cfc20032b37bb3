/* Internal to the ssm tool: the software rasteriser and PNG writer (raster.c), the report
   (report.c) and `ssm build` (cmd_build.c). raster.c depends on libc and libm only, so a test
   can include it alone. */
#ifndef SSM_REPORT_H
#define SSM_REPORT_H
#include <stddef.h>
#include <stdint.h>

/* ---------------------------------------------------------------- raster.c */
/* An RGB image with a depth buffer; pixel (x, y) at rgb[3 * (y * w + x)], y = 0 the top row. */
typedef struct rs_image { int w, h; unsigned char *rgb; double *z; } rs_image;
/* Orthographic camera: camera = R (world - centre), R's rows the screen right, screen up and
   towards-the-viewer axes; pixel = (w/2 + scale x, h/2 - scale y). */
typedef struct rs_view { double R[9], centre[3], scale; } rs_view;
/* Lambert shading: intensity = ambient + diffuse |n . l| (two-sided, so a mesh of either winding
   shades the same), l the unit light direction in camera coordinates. */
typedef struct rs_light { double dir[3], ambient, diffuse; } rs_light;

int rs_image_init(rs_image *im, int w, int h, const unsigned char bg[3]);   /* 0, or -1 (memory) */
void rs_image_free(rs_image *im);
void rs_light_default(rs_light *l);   /* from the upper left in front: ambient 0.25, diffuse 0.75 */
/* The fixed views: 0 front (looking along -z of the frame), 1 side (along +x), 2 top (along -y),
   each relative to the frame F (row-major rotation; NULL = the world axes). */
void rs_view_axes(double R[9], int view, const double *F);
/* centre and scale so that every point fits the image with margin (fraction of the size). */
void rs_view_fit(rs_view *v, const double R[9], const double *pts, size_t n, int w, int h, double margin);
/* Principal axes of a point set, rows by decreasing spread, right-handed (for rs_view_axes). */
void rs_principal_frame(double F[9], const double *pts, size_t n);
/* Triangles with a z-buffer. scalar (one per vertex, may be NULL) is coloured by viridis over
   [lo, hi]; NULL: the flat colour rgb. gouraud: per-vertex normals (area-weighted) and colours
   interpolated; otherwise one normal and colour per face. */
int rs_draw_mesh(rs_image *im, const rs_view *v, const rs_light *l, const double *pts, size_t nv, const uint32_t *tris,
                 size_t nt, const double *scalar, double lo, double hi, const unsigned char rgb[3], int gouraud);
void rs_viridis(double t, unsigned char rgb[3]);   /* t in [0, 1], clamped */
/* PNG (8-bit RGB, filter Up, zlib with one fixed-Huffman deflate block and LZ77 matches) into a
   malloc'd buffer. 0, or -1 (memory / size). */
int rs_png_encode(unsigned char **out, size_t *n, const unsigned char *rgb, int w, int h);
uint32_t rs_adler32(uint32_t a, const unsigned char *p, size_t n);    /* start with 1 */
/* Base64 (RFC 4648) of n bytes, NUL-terminated, malloc'd; NULL when out of memory. */
char *rs_base64(const unsigned char *p, size_t n);
/* An image as "data:image/png;base64,...", malloc'd (NULL on failure). */
char *rs_png_data_uri(const rs_image *im);

/* ---------------------------------------------------------------- report.c */
/* One model's figures (mean per-vertex mm convention; compactness in mm^2). */
typedef struct rep_eval {
    size_t K, N, nm, n_modes_model;      /* shapes, points, M = 1..nm evaluated, modes kept (98%) */
    double total_variance;
    double *variance, *comp, *comp_sd, *comp_ratio, *gen, *gen_sd, *spec, *spec_sd;   /* nm each */
} rep_eval;
void rep_eval_free(rep_eval *e);

typedef struct rep_subject {
    char name[128], input[1024];
    int ok, excluded, resumed;
    char error[256], flags[512];        /* "" when none */
    double mean_mm, max_mm, seconds;    /* NaN when unknown */
    double corr_mm;                     /* ground-truth correspondence error, NaN when none */
    char *picture;                      /* data URI of a flagged subject's picture, or NULL */
} rep_subject;

typedef struct rep_pics { char *mean[3], *minus[4][3], *plus[4][3]; size_t n_modes; double vmax; } rep_pics;

typedef struct rep_method {
    char name[32];
    char tmpl[1024];
    size_t K;                           /* subjects (inputs) */
    rep_subject *subj;
    size_t n_ok, n_failed, n_flagged, n_resumed;
    rep_eval all, after;                /* the model of every corresponded subject; after --exclude */
    int has_after;
    rep_eval aug;                       /* --augment: the real subjects (after exclusion) + artificial ones */
    int has_aug;
    char aug_label[64];                 /* "+ 20 ccbd" */
    rep_pics pics;                      /* of the last model (after exclusion when there is one) */
    double corr_mean, corr_max;         /* ground truth: mean and worst over subjects, NaN when none */
    double naive_mean;                  /* ideal naive reference, NaN when none */
    double seconds;
} rep_method;

typedef struct rep_build {
    const char *title, *out_dir, *command;
    rep_method *m;
    size_t n_methods;
    char excluded[1024];                /* "a, b" or "" */
    double seconds;
} rep_build;

/* Fit (similarity GPA + PCA, 98% of the variance) and evaluate (M = 1..min(K-1, 10), samples
   specificity draws) the ok rows of X (K x 3N); write DIR/model.ssm, DIR/mean.vtk and
   DIR/mode<m>_minus3.vtk / _plus3.vtk (per-vertex variance scalars) for the first modes; render
   their pictures into pics (may be NULL); with names (K subject names, may be NULL) also
   DIR/maps/<name>.vtk: each subject's mesh with the arrays `variance` and `deviation_mm`
   (distance from the mean after alignment). Returns 0, or -1 with a message in err. */
int rep_model_eval(rep_eval *ev, rep_pics *pics, const char *dir, const double *X, const int *ok, size_t K, size_t N,
                   const uint32_t *tris, size_t nt, size_t samples, const char *const *names, char *err, size_t en);
void rep_pics_free(rep_pics *p);
/* Evaluation only (no files) of the ok rows of X with na training-only shapes XA (na x 3N; src[i]:
   the index among the ok rows each was made from, or (size_t)-1): ssm_eval_params.n_train_only. */
int rep_eval_augmented(rep_eval *ev, const double *X, const int *ok, size_t K, size_t N, const double *XA, size_t na,
                       const size_t *src, size_t samples, char *err, size_t en);
/* A picture (front view, coloured by scalar or flat) of one mesh: data URI or NULL. */
char *rep_picture(const double *v, size_t nv, const uint32_t *t, size_t nt, const double *scalar, double lo, double hi,
                  int w, int h, int view);
/* Write DIR-level metrics.json and report.html. 0, or -1 with a message in err. */
int rep_write_metrics(const char *path, const rep_build *b, char *err, size_t en);
int rep_write_html(const char *path, const rep_build *b, char *err, size_t en);
/* Legacy ASCII VTK polydata with an optional per-vertex scalar array (name). */
int rep_write_vtk(const char *path, const double *v, size_t nv, const uint32_t *t, size_t nt, const char *name,
                  const double *scalar);

/* A small JSON reader (report.c), enough for qc.json: a tree of values. */
typedef enum { RJ_NULL, RJ_BOOL, RJ_NUM, RJ_STR, RJ_ARR, RJ_OBJ } rj_type;
typedef struct rj_val {
    rj_type type;
    double num;                         /* RJ_NUM, RJ_BOOL */
    char *str;                          /* RJ_STR (decoded) */
    size_t n;                           /* RJ_ARR, RJ_OBJ: children */
    struct rj_val *kids;
    char **keys;                        /* RJ_OBJ */
    const char *src; size_t src_len;    /* the value's text in the parsed buffer */
} rj_val;
int rj_parse(rj_val *v, const char *text, size_t n);   /* 0, or -1 (syntax / memory) */
void rj_free(rj_val *v);
const rj_val *rj_get(const rj_val *obj, const char *key);   /* NULL if absent or not an object */
double rj_num(const rj_val *v, double dflt);                 /* number, or dflt */
const char *rj_str(const rj_val *v);                         /* string, or NULL */

/* ---------------------------------------------------------------- cmd_build.c */
int cmd_build(int argc, char **argv);
/* Per-subject ground truth for the report (the demo): fills corr[k] (mm, NaN when unknown) for
   the corresponded rows of X (K x 3N, the template row tk), and the naive reference. */
typedef struct build_truth {
    int (*fn)(void *user, const char *method, const double *X, const int *ok, size_t K, size_t N, size_t tk,
              double *corr, double *naive);
    void *user;
} build_truth;
typedef struct build_opts {
    const char *out, *tmpl;
    const char *methods[8];
    size_t n_methods, jobs, samples;
    char **inputs; size_t n_inputs;
    char **exclude; size_t n_exclude;
    const char *extra;                  /* extra options for every correspond call, "" none */
    const build_truth *truth;           /* NULL: none */
    const char *title, *command;        /* the report's title and the command line shown */
    const char *augment;                /* "ccbd" (ssm augment --method), NULL none */
    size_t augment_count;
    size_t groupwise;                   /* groupwise rounds of the methods that have them, 0 = pairwise */
} build_opts;
/* The whole pipeline; returns the exit status (0, 1 some subject failed or a stage failed). */
int build_run(const build_opts *o, rep_build *summary_out);
void build_summary_free(rep_build *b);
#endif
