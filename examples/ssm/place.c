/* Placement shared by every correspondence method of the ssm tool (gadsm, nicp, naive):
   the template's points posed on a subject's surface points before any non-rigid step.
   Measurement hooks (environment; for ground-truth experiments, not for users):
     SSM_PLACE_ORACLE="16 numbers"  that 4x4 transform instead of any placement (a known pose:
                                    isolates what the later stages do from placement errors);
     SSM_PLACE_MODEL (0 affine, 1 scaled, 2 similarity), SSM_PLACE_SCORE (0 chamfer,
     1 GMM objective), SSM_PLACE_PRIOR, SSM_PLACE_MAXROT, SSM_PLACE_POINTS, SSM_PLACE_SCREEN:
                                    gmmreg_place_params fields, for tuning runs. */
#define _POSIX_C_SOURCE 200809L
#include "cli.h"
#include "gmm_reg.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>

static double env_num(const char *k, double def)
{
    const char *s = getenv(k);
    return s && *s ? atof(s) : def;
}

int cli_place(cli_place_result *res, const double *mv, size_t m, const double *fx, size_t n, int mode,
              char *err, size_t en)
{
    gmmreg_result r;
    size_t i;
    memset(res, 0, sizeof *res);
    for (i = 0; i < 16; i++) res->T[i] = i % 5 == 0;
    if (getenv("SSM_PLACE_ORACLE")) {
        const char *q = getenv("SSM_PLACE_ORACLE"); char *e2;
        for (i = 0; i < 16; i++) { res->T[i] = strtod(q, &e2); q = e2; }
        snprintf(res->desc, sizeof res->desc, "oracle");
        return 0;
    }
    if (mode == CLI_PLACE_SIMILARITY) {
        /* shapekit 0.2: GMM-L2 similarity from the identity on 1500-point grid subsets */
        static const double sc[4] = {1.0, 0.5, 0.3, 0.2};
        gmmreg_gmm_params gp;
        gmmreg_gmm_info gi;
        size_t na, nb;
        double *ga = cli_grid_subset_points(mv, m, 1500, &na), *gb = cli_grid_subset_points(fx, n, 1500, &nb);
        if (!ga || !gb) { free(ga); free(gb); snprintf(err, en, "out of memory"); return -1; }
        memset(&gp, 0, sizeof gp);
        gp.model = GMMREG_SIMILARITY; gp.dim = 3; gp.scales = sc; gp.nscales = 4;
        r = gmmreg_gmm(res->T, ga, na, gb, nb, &gp, &gi);
        free(ga); free(gb);
        snprintf(res->desc, sizeof res->desc, "gmm-similarity");
        res->starts = 1; res->affine = 0;
    } else {
        gmmreg_place_params pp;
        gmmreg_place_info pi;
        memset(&pp, 0, sizeof pp);
        pp.model = mode == CLI_PLACE_MULTI_SIMILARITY ? GMMREG_PLACE_SIMILARITY : (gmmreg_place_model)(int)env_num("SSM_PLACE_MODEL", 0);
        pp.score = (gmmreg_place_score)(int)env_num("SSM_PLACE_SCORE", 0);
        pp.prior_deg = env_num("SSM_PLACE_PRIOR", 0);
        pp.max_rotation_deg = env_num("SSM_PLACE_MAXROT", 0);
        pp.points = (size_t)env_num("SSM_PLACE_POINTS", 0);
        pp.screen_points = (size_t)env_num("SSM_PLACE_SCREEN", 0);
        r = gmmreg_place(res->T, mv, m, fx, n, &pp, &pi);
        if (r == GMMREG_OK) {
            res->starts = pi.n_starts; res->chosen = pi.chosen; res->affine = pi.affine;
            res->rotation_deg = pi.rotation_deg; res->chamfer = pi.chamfer;
            for (i = 0; i < (size_t)pi.n_starts && i < 8; i++) { res->start_deg[i] = pi.start_deg[i]; res->score[i] = pi.score[i]; }
        }
        snprintf(res->desc, sizeof res->desc, "multistart-%s", pi.affine ? "affine" : "similarity");
    }
    if (r != GMMREG_OK) { snprintf(err, en, "placement: %s", gmmreg_result_string(r)); return -1; }
    return 0;
}

size_t cli_place_json(char *buf, size_t n, const cli_place_result *r)
{
    size_t k = 0;
    int i;
#define CLI__PUT(...) do { int w_ = snprintf(buf + k, k < n ? n - k : 0, __VA_ARGS__); if (w_ > 0) k += (size_t)w_; if (k > n) k = n; } while (0)
    CLI__PUT(", \"placement_starts\": %d, \"placement_chosen\": %d, \"placement_rotation_deg\": %.4g, "
             "\"placement_chamfer_mm\": %.4g, \"placement_start_deg\": [", r->starts, r->chosen, r->rotation_deg, r->chamfer);
    for (i = 0; i < r->starts && i < 8; i++) CLI__PUT("%s%.4g", i ? ", " : "", r->start_deg[i]);
    CLI__PUT("], \"placement_score\": [");
    for (i = 0; i < r->starts && i < 8; i++) CLI__PUT("%s%.6g", i ? ", " : "", r->score[i] < 1e300 ? r->score[i] : -1.0);
    CLI__PUT("], \"placement_matrix\": [");
    for (i = 0; i < 16; i++) CLI__PUT("%s%.9g", i ? ", " : "", r->T[i]);
    CLI__PUT("]");
#undef CLI__PUT
    return k;
}
